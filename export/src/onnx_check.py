"""Checks an ONNX model with the ONNX checker (full_check) and runs it in ONNX Runtime.

Usage: onnx_check.py MODEL.onnx OUTDIR [NAME=INPUT.npy ...]
Prints one JSON object: opset, operator types, metadata_props, inputs and outputs as the
runtime sees them; writes each output as OUTDIR/<name>.npy.
"""

import json
import sys

import numpy as np
import onnx
import onnxruntime as ort


def main() -> None:
    path, out_dir, *feeds = sys.argv[1:]
    model = onnx.load(path)
    onnx.checker.check_model(model, full_check=True)
    inputs = {}
    for feed in feeds:
        name, file = feed.split("=", 1)
        inputs[name] = np.load(file)
    options = ort.SessionOptions()
    options.graph_optimization_level = ort.GraphOptimizationLevel.ORT_DISABLE_ALL
    session = ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])
    outputs = session.run(None, inputs) if inputs else []
    names = [o.name for o in session.get_outputs()]
    for name, value in zip(names, outputs):
        np.save(f"{out_dir}/{name}.npy", value)
    print(
        json.dumps(
            {
                "opset": [{"domain": o.domain, "version": o.version} for o in model.opset_import],
                "ops": sorted({n.op_type for n in model.graph.node}),
                "metadata": {p.key: p.value for p in model.metadata_props},
                "inputs": [
                    {"name": i.name, "shape": [d if isinstance(d, int) else str(d) for d in i.shape]}
                    for i in session.get_inputs()
                ],
                "outputs": [
                    {"name": o.name, "shape": [d if isinstance(d, int) else str(d) for d in o.shape]}
                    for o in session.get_outputs()
                ],
                "initializers": len(model.graph.initializer),
            }
        )
    )


if __name__ == "__main__":
    main()
