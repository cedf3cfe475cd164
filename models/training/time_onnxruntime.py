"""Times onnxruntime on a graspcaps ONNX model with the parity fixture's views, every input the
model takes (the points, and for a geometry model the fixture's segment geometry), for the Rust
inference benchmark's ratio (benches/inference.rs runs this with GRASPCAPS_PYTHON set).

    python time_onnxruntime.py MODEL.onnx FIXTURE.safetensors BATCH [THREADS]

Prints one line: `onnxruntime batch B: M ms per forward pass (median of N)`.
"""

import sys
import time

import numpy as np
import onnxruntime as ort
from safetensors.numpy import load_file


def batch_of(values, batch):
    """`batch` rows of `values`, its rows in turn (as the Rust bench takes them)."""
    return np.concatenate([values] * (batch // len(values) + 1))[:batch].astype(np.float32)


def main(model, fixture, batch, threads=2):
    tensors = load_file(fixture)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    sess = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
    names = [i.name for i in sess.get_inputs()]
    feed = {"points": batch_of(tensors["points"], batch)}
    for name in names:
        if name != "points":
            if name not in tensors:
                sys.exit(f"{fixture}: the model takes `{name}`, which the fixture does not hold")
            feed[name] = batch_of(tensors[name], batch)
    for _ in range(3):
        sess.run(None, feed)
    times = []
    for _ in range(20):
        t = time.perf_counter()
        sess.run(None, feed)
        times.append(time.perf_counter() - t)
    print(f"onnxruntime batch {batch}: {1000 * float(np.median(times)):.2f} ms per forward pass (median of {len(times)})")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]) if len(sys.argv) > 4 else 2)
