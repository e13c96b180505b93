//! ste-gate (placeholder).
