//! Integration tests of ste-vln: one binary, one module per area.

mod bag_bad_input;
mod bag_conformance;
mod bag_real;
mod bag_roundtrip;
mod bag_tool;
mod gate_faults;
mod gate_nav2;
mod gate_safety;
mod infer_minilm;
mod kg_demo;
mod kg_oracle;
mod msgs_cdr;
mod readme;
mod support;
