//! Integration tests of ste-vln: one binary, one module per area.

mod support;
