"""Export a trained checkpoint to one self-contained ONNX file with the model contract in its
metadata_props, check it against onnxruntime, and write the parity fixture the Rust tests use.

    python export.py --checkpoint DIR/graspcaps.pt --data DATASET --out ../graspcaps.onnx \
        --fixture ../../tests/data/model/graspcaps-parity.safetensors
"""

import argparse
import copy
import hashlib
import json

import numpy as np
import onnx
import onnxruntime as ort
import torch
import torch.nn.functional as F
from safetensors.numpy import load_file, save_file

import net
import train

OUTPUTS = ["scores", "quaternion", "quality", "width", "reconstruction"]
# Held-out views compared between torch and onnxruntime after the export.
PARITY_VIEWS = 16


def fold_batch_norm(bn):
    """A batch norm with its running statistics as a per-channel scale and shift: s z + t."""
    s = bn.weight.detach() / torch.sqrt(bn.running_var + bn.eps)
    return s, bn.bias.detach() - bn.running_mean * s


class FactoredEdgeConv(torch.nn.Module):
    """The inference form of a trained EdgeConv, equal to it in exact arithmetic but about k
    times cheaper. The edge convolution W [x_j - x_i, x_i] = A x_j + (B - A) x_i with W = [A | B];
    batch norm (running statistics) is a per-channel s z + t, so its scale folds into A and B;
    LeakyReLU is increasing, so the max over the k neighbours moves inside it:

        out_i = LeakyReLU(max_{j in knn(i)} (s A) x_j + (s (B - A)) x_i + t)

    The convolution then runs once per point instead of once per edge, and only the gather and the
    max touch the N x k edges. Points stay in the [B, N, C] layout, so no transposes are needed."""

    def __init__(self, layer, points):
        super().__init__()
        self.points = points
        conv, bn = layer.conv[0], layer.conv[1]
        w = conv.weight.detach()[:, :, 0, 0]
        cin = w.shape[1] // 2
        a, b = w[:, :cin], w[:, cin:]
        s, t = fold_batch_norm(bn)
        self.register_buffer("neighbour", (s[:, None] * a).T.contiguous())
        self.register_buffer("centre", (s[:, None] * (b - a)).T.contiguous())
        self.register_buffer("shift", t)
        self.k = layer.k
        self.slope = layer.conv[2].negative_slope

    def forward(self, x):
        b, n, _ = x.shape
        assert n == self.points
        # k-NN: net.knn ranks row i by -|x_i|^2 + 2 x_i.x_j - |x_j|^2; the first term is the same
        # along the row, and the rest is one product [x_i, 1] . [2 x_j, -|x_j|^2].
        sq = torch.sum(x**2, dim=2, keepdim=True)
        left = torch.cat((x, torch.ones_like(sq)), dim=2)
        right = torch.cat((2 * x, -sq), dim=2)
        idx = torch.matmul(left, right.transpose(2, 1)).topk(k=self.k, dim=-1)[1]
        # Row offsets of each view in the flattened [B * N, C] features, as int64 data (an
        # arange over the symbolic batch would reach tract as symbolic-dimension arithmetic).
        base = (torch.cumsum(torch.ones_like(idx[:, :1, :1]), dim=0) - 1) * self.points
        p = torch.matmul(x, self.neighbour)
        g = p.reshape(b * n, -1)[(idx + base).view(-1), :].view(b, n, self.k, -1)
        q = torch.matmul(x, self.centre) + self.shift
        return F.leaky_relu(g.max(dim=2)[0] + q, self.slope)


class FactoredDgcnn(torch.nn.Module):
    """net.Dgcnn with FactoredEdgeConv layers and the shared MLP's batch norm folded in."""

    def __init__(self, dgcnn):
        super().__init__()
        self.stride = dgcnn.stride
        points = len(range(0, net.POINTS, dgcnn.stride))
        self.layers = torch.nn.ModuleList(FactoredEdgeConv(layer, points) for layer in dgcnn.layers)
        conv, bn, act = dgcnn.mlp
        s, t = fold_batch_norm(bn)
        self.register_buffer("weight", (s[:, None] * conv.weight.detach()[:, :, 0]).T.contiguous())
        self.register_buffer("shift", t)
        self.slope = act.negative_slope

    def forward(self, pts):
        x = pts[:, :: self.stride, :]
        feats = []
        for layer in self.layers:
            x = layer(x)
            feats.append(x)
        h = torch.matmul(torch.cat(feats, dim=2), self.weight) + self.shift
        # LeakyReLU is increasing: the max over points may come first.
        return F.leaky_relu(h.max(dim=1)[0], self.slope)


class Exported(torch.nn.Module):
    """Inference wrapper: the feature extractor in its factored form (FactoredDgcnn); the winning
    capsule masks the rest inside the graph."""

    def __init__(self, model):
        super().__init__()
        model.features = FactoredDgcnn(model.features)
        self.model = model

    def forward(self, points, geometry=None):
        scores, recon, quat, quality, width = self.model(points, None, geometry)
        return scores, quat, quality, width, recon


def factored_difference(model, points, geometry):
    """Largest difference between the network as trained and its factored form (Exported), both
    in float64 with the folded weights computed in float64: rounding only, where the rewrite is
    exact. (In float32 a near-tie in a k-NN graph may pick another neighbour in either form.)"""
    reference = copy.deepcopy(model).double().eval()
    factored = Exported(copy.deepcopy(model).double()).eval()
    worst = 0.0
    for start in range(0, len(points), 64):
        batch = torch.from_numpy(points[start : start + 64].astype(np.float64))
        geo = None if geometry is None else geometry[start : start + 64].double()
        with torch.no_grad():
            scores, recon, quat, quality, width = reference(batch, None, geo)
            got = factored(batch, geo)
        want = (scores, quat, quality, width, recon)
        worst = max(worst, max(float((a - b).abs().max()) for a, b in zip(want, got)))
    return worst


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
    ap.add_argument("--check-views", type=int, help="held-out views for the float64 check of the factored form (default: all)")
    args = ap.parse_args()

    ck = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    state = ck["state"]
    model = net.build(state["arch"], state["preset"], state.get("geometry", False))
    model.load_state_dict(ck["model"])
    model.eval()
    data = load_file(args.data)
    test, which = np.where(data["split"] == 1)[0], "held-out"
    if len(test) == 0:
        # A file with no held-out views (export-training --holdout 0): check on the training ones.
        test, which = np.arange(len(data["split"])), "training"
    if len(test) == 0:
        raise SystemExit(f"{args.data}: no views to check the export on")
    checked = test[: args.check_views]
    geometry = None
    if model.geometry:
        views = {k: torch.from_numpy(data[k][test].copy()) for k in ("points", "scale", "centre")}
        geometry = train.with_geometry(views)["geometry"]  # of the held-out views, in `test` order

    def geo(rows):
        return None if geometry is None else geometry[rows]

    factored_diff = factored_difference(model, data["points"][checked], geo(slice(0, len(checked))))
    print(f"factored vs trained network (float64, {len(checked)} {which} views): max abs difference {factored_diff:.2e}")
    assert factored_diff < 1e-9, factored_diff
    wrapped = Exported(model).eval()

    example = torch.from_numpy(data["points"][test[:2]].copy())
    names = ["points", "geometry"] if model.geometry else ["points"]
    torch.onnx.export(
        wrapped,
        (example, geo(slice(0, 2))) if model.geometry else (example,),
        args.out,
        input_names=names,
        output_names=OUTPUTS,
        dynamic_axes={**{i: {0: "batch"} for i in names}, **{o: {0: "batch"} for o in OUTPUTS}},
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
        "graspcaps.input": "points [batch, 1024, 3] float32" + (", geometry [batch, 6] float32" if model.geometry else ""),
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
        "graspcaps.test_grasp_accuracy": "none" if final["grasp_accuracy"] is None else f"{final['grasp_accuracy']:.4f}",
        "graspcaps.test_confusion": json.dumps(final["confusion"]),
        "graspcaps.test_samples": str(final["samples"]),
        "graspcaps.graph": "inference form: EdgeConv factored as LeakyReLU(max_j (sA) x_j + s(B - A) x_i + t), batch norms folded (export.py FactoredEdgeConv)",
        "graspcaps.factored_f64_max_abs_diff": f"{factored_diff:.3e}",
    }
    if model.geometry:
        meta["graspcaps.geometry"] = json.dumps(net.GEOMETRY)
        meta["graspcaps.geometry_definition"] = (
            "of the 1024 prepared points back in metres: heights above the table plane (simulator: base z = 0), "
            "highest, lowest, difference; square roots of the two largest eigenvalues of the points' covariance "
            "moved onto the plane; log of the normalisation scale of those points (net.segment_geometry)")
    del m.metadata_props[:]
    for k, v in meta.items():
        p = m.metadata_props.add()
        p.key, p.value = k, v
    onnx.checker.check_model(m)
    onnx.save(m, args.out)

    sess = ort.InferenceSession(args.out, providers=["CPUExecutionProvider"])

    # Parity: torch against onnxruntime here; tract against these same numbers in the Rust tests.
    # In float32 a k-NN near-tie may pick another neighbour in either (checked on the fine-tuning
    # loop's tuned network: two of 16 views, one decided otherwise by torch, one by onnxruntime,
    # by 3e-3 and 3e-2, where the other matched float64 to 1e-6). So each view is compared: one
    # that differs by 1e-4 or more must match the float64 network in torch or in onnxruntime (to
    # 1e-4: rounding decided it), and at most a quarter of the views may differ. The fixture
    # takes the first three views that agree.
    reference = copy.deepcopy(wrapped).double().eval()

    def outputs(rows):
        """Feeds, torch's float32 outputs and onnxruntime's for the held-out views `rows`."""
        x = torch.from_numpy(data["points"][test[rows]].copy())
        g = geo(torch.from_numpy(rows))
        feeds = {"points": x.numpy(), **({"geometry": g.numpy()} if model.geometry else {})}
        with torch.no_grad():
            f32 = [t.numpy() for t in wrapped(x, g)]
        return feeds, f32, sess.run(OUTPUTS, feeds)

    def apart(a, b):
        return max(float(np.abs(x - y).max()) for x, y in zip(a, b))

    compared = min(len(test), PARITY_VIEWS)
    agree, differ = [], []
    for v in range(compared):
        feeds, f32, got = outputs(np.array([v]))
        d = apart(f32, got)
        if d < 1e-4:
            agree.append(v)
            continue
        g = None if geometry is None else torch.from_numpy(feeds["geometry"]).double()
        with torch.no_grad():
            f64 = [t.numpy() for t in reference(torch.from_numpy(feeds["points"]).double(), g)]
        rounding = min(apart(f32, f64), apart(got, f64)) < 1e-4
        differ.append((v, d, rounding))
        print(f"view {v}: onnxruntime vs torch {d:.2e}, {'a near-tie float32 rounding decided' if rounding else 'not rounding'}")
    print(f"onnxruntime vs torch: {len(agree)} of {compared} held-out views within 1e-4")
    assert all(r for _, _, r in differ), differ
    assert 4 * len(differ) <= compared, differ
    assert len(agree) >= min(3, compared), agree
    rows = np.array(agree[:3])
    feeds, _, got = outputs(rows)
    # A geometry model's fixture also keeps the views' centre and scale: the Rust tests compute the
    # geometry from them and the points, as replay does, against the geometry fed here.
    extra = {k: data[k][test[rows]].copy() for k in ("centre", "scale")} if model.geometry else {}
    save_file({**feeds, **extra, **{o: g for o, g in zip(OUTPUTS, got)}}, args.fixture, metadata={"model_sha256": sha256(args.out)})
    print(f"wrote {args.out} and {args.fixture}")


if __name__ == "__main__":
    main()
