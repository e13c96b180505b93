//! ste-node (placeholder).
