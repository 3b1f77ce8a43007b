//! ONNX export of cotnav models for TensorRT, and its verification against an independent runtime.
