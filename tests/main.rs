//! Integration tests of ste-vln, one module per area.
