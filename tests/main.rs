//! Integration tests of ste-vln: one binary, one module per area.

mod support;
mod gate_faults;
mod gate_nav2;
mod gate_safety;
mod bag_real;
mod bag_conformance;
mod bag_roundtrip;
mod infer_minilm;
mod msgs_cdr;
mod bag_tool;
mod bag_bad_input;
mod kg_oracle;
mod kg_demo;
