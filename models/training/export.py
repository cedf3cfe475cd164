"""Export a trained checkpoint to one self-contained ONNX file with the model contract in its
metadata_props, check it against onnxruntime, and write the parity fixture the Rust tests use.

    python export.py --checkpoint DIR/graspcaps.pt --data DATASET --out ../graspcaps.onnx \
        --fixture ../../tests/data/model/graspcaps-parity.safetensors
"""

import argparse
import hashlib
import json

import numpy as np
import onnx
import onnxruntime as ort
import torch
from safetensors.numpy import load_file, save_file

import net

OUTPUTS = ["scores", "quaternion", "quality", "width", "reconstruction"]


class Exported(torch.nn.Module):
    """Inference wrapper: the winning capsule masks the rest inside the graph."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, points):
        scores, recon, quat, quality, width = self.model(points)
        return scores, quat, quality, width, recon


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", required=True, help="the dataset it was trained on (hashed into the metadata; fixture inputs)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--fixture", required=True)
    args = ap.parse_args()

    ck = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    state = ck["state"]
    model = net.build(state["arch"], state["preset"])
    model.load_state_dict(ck["model"])
    model.eval()
    wrapped = Exported(model).eval()

    data = load_file(args.data)
    test = np.where(data["split"] == 1)[0]
    example = torch.from_numpy(data["points"][test[:2]].copy())
    torch.onnx.export(
        wrapped,
        (example,),
        args.out,
        input_names=["points"],
        output_names=OUTPUTS,
        dynamic_axes={"points": {0: "batch"}, **{o: {0: "batch"} for o in OUTPUTS}},
        opset_version=17,
        dynamo=False,
    )
    m = onnx.load(args.out)
    final = state["final"]
    meta = {
        "graspcaps.format": "graspcaps-model-1",
        "graspcaps.arch": state["arch"],
        "graspcaps.preset": state["preset"],
        "graspcaps.classes": json.dumps(net.CLASSES),
        "graspcaps.input": "points [batch, 1024, 3] float32",
        "graspcaps.normalisation": "centre (mean x, mean y, (min z + max z) / 2) in the base frame (z up), divide by the largest absolute coordinate",
        "graspcaps.point_order": "morton-10bit-xyz (quantised over [-1, 1], ties by x, y, z)",
        "graspcaps.outputs": json.dumps(OUTPUTS),
        "graspcaps.quaternion_order": "x,y,z,w",
        "graspcaps.gripper_frame": "origin at the grasp centre; +z approach, +y closing direction, x = y cross z; rotation of the gripper frame in the base frame",
        "graspcaps.width_unit": "m",
        "graspcaps.dataset_sha256": sha256(args.data),
        "graspcaps.train_samples": str(state["train_samples"]),
        "graspcaps.epochs": str(state["epoch"]),
        "graspcaps.test_accuracy": f"{final['accuracy']:.4f}",
        "graspcaps.test_grasp_accuracy": f"{final['grasp_accuracy']:.4f}",
        "graspcaps.test_confusion": json.dumps(final["confusion"]),
        "graspcaps.test_samples": str(final["samples"]),
    }
    del m.metadata_props[:]
    for k, v in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = k, v
    onnx.checker.check_model(m)
    onnx.save(m, args.out)

    # Parity: torch against onnxruntime here; tract against these same numbers in the Rust tests.
    inputs = torch.from_numpy(data["points"][test[:3]].copy())
    with torch.no_grad():
        expected = [t.numpy() for t in wrapped(inputs)]
    sess = ort.InferenceSession(args.out, providers=["CPUExecutionProvider"])
    got = sess.run(OUTPUTS, {"points": inputs.numpy()})
    worst = max(float(np.abs(a - b).max()) for a, b in zip(expected, got))
    print(f"onnxruntime vs torch: max abs difference {worst:.2e}")
    assert worst < 1e-4, worst
    save_file({"points": inputs.numpy(), **{o: g for o, g in zip(OUTPUTS, got)}}, args.fixture, metadata={"model_sha256": sha256(args.out)})
    print(f"wrote {args.out} and {args.fixture}")


if __name__ == "__main__":
    main()
