//! ste-vision: camera input for ste-vln (decoding, back-projection, panoramas, waypoint candidates).
