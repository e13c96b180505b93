//! ste-infer (placeholder).
