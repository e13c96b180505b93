//! ste-kg (placeholder).
