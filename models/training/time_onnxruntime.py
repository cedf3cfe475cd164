"""Times onnxruntime on a graspcaps ONNX model with the parity fixture's clouds, for the Rust
inference benchmark's ratio (benches/inference.rs runs this with GRASPCAPS_PYTHON set).

    python time_onnxruntime.py MODEL.onnx FIXTURE.safetensors BATCH [THREADS]

Prints one line: `onnxruntime batch B: M ms per forward pass (median of N)`.
"""

import sys
import time

import numpy as np
import onnxruntime as ort
from safetensors.numpy import load_file


def main(model, fixture, batch, threads=2):
    pts = load_file(fixture)["points"]
    x = np.concatenate([pts] * (batch // len(pts) + 1))[:batch].astype(np.float32)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    sess = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
    for _ in range(3):
        sess.run(None, {"points": x})
    times = []
    for _ in range(20):
        t = time.perf_counter()
        sess.run(None, {"points": x})
        times.append(time.perf_counter() - t)
    print(f"onnxruntime batch {batch}: {1000 * float(np.median(times)):.2f} ms per forward pass (median of {len(times)})")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]) if len(sys.argv) > 4 else 2)
