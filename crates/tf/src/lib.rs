//! ste-tf: a TF buffer for /tf and /tf_static on nalgebra isometries.
