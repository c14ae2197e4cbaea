"""The front-ends: the report, sweeps, ONNX export, and the command line over them."""
