//! ste-policy: the STE-VLN policy runtime (exported ONNX policy and knowledge-guided baseline).
