"""A training checkpoint from an exported model: continue training the shipped network when only its
ONNX file is at hand (the repository ships models/*.onnx, not the checkpoints).

    python from_onnx.py --onnx ../graspcaps.onnx --metrics logs/graspcaps-metrics.json \
        --fixture ../../tests/data/model/graspcaps-parity.safetensors --out ckpt-shipped

export.py folds every batch norm into the layer before it (FactoredEdgeConv, FactoredDgcnn), so
the statistics are gone. The checkpoint puts the folded weights back into net.py's layers and
gives each batch norm unit statistics (mean 0, variance 1 - eps, scale 1, its shift as the bias):
the same function, which the script checks against the parity fixture's onnxruntime outputs. Its
state says `frozen_batch_norm`, so train.py keeps those layers in evaluation mode (the unit
statistics are not overwritten by batch statistics) while the rest trains. The training history
comes from the metrics file train.py wrote for the exported checkpoint; its epochs and held-out
accuracy must be the ones the model's metadata names.
"""

import argparse
import json
import os

import numpy as np
import onnx
import torch
from onnx import numpy_helper
from safetensors.numpy import load_file

import net


def unit_batch_norm(bn, shift):
    """`bn` as the identity plus `shift` in evaluation mode: s = 1 / sqrt(var + eps) = 1, t = shift."""
    with torch.no_grad():
        bn.weight.fill_(1.0)
        bn.bias.copy_(shift)
        bn.running_mean.zero_()
        bn.running_var.fill_(1.0 - bn.eps)


def load_weights(model, weights):
    """Fills `model` (net.GraspCaps or net.Baseline) from the exported initialisers."""
    used = set()

    def take(name):
        if name not in weights:
            raise SystemExit(f"the ONNX file has no initialiser {name}: not an export.py model of this net.py")
        used.add(name)
        return torch.from_numpy(weights[name].copy())

    feats = model.features
    with torch.no_grad():
        for i, layer in enumerate(feats.layers):
            conv, bn = layer.conv[0], layer.conv[1]
            a = take(f"model.features.layers.{i}.neighbour").T  # s A
            b = take(f"model.features.layers.{i}.centre").T + a  # s (B - A) + s A
            conv.weight.copy_(torch.cat((a, b), dim=1)[:, :, None, None])
            unit_batch_norm(bn, take(f"model.features.layers.{i}.shift"))
        conv, bn, _ = feats.mlp
        conv.weight.copy_(take("model.features.weight").T[:, :, None])
        unit_batch_norm(bn, take("model.features.shift"))
        for name, p in list(model.named_parameters()) + list(model.named_buffers()):
            if name.startswith("features."):
                continue
            key = f"model.{name}"
            if key in weights:
                p.copy_(take(key))
            elif not name.endswith("num_batches_tracked"):
                raise SystemExit(f"the ONNX file has no initialiser {key}")
    left = set(weights) - used
    if left:
        raise SystemExit(f"initialisers this net.py does not use: {sorted(left)[:5]}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--onnx", required=True)
    ap.add_argument("--metrics", required=True, help="the metrics JSON train.py wrote for the exported checkpoint")
    ap.add_argument("--fixture", required=True, help="the model's parity fixture (export.py --fixture)")
    ap.add_argument("--out", required=True, help="checkpoint directory (ARCH.pt is written there)")
    args = ap.parse_args()

    m = onnx.load(args.onnx)
    meta = {p.key: p.value for p in m.metadata_props}
    if meta.get("graspcaps.format") != "graspcaps-model-1":
        raise SystemExit(f"{args.onnx}: not a graspcaps model (format {meta.get('graspcaps.format')!r})")
    arch, preset = meta["graspcaps.arch"], meta["graspcaps.preset"]
    with open(args.metrics) as f:
        state = json.load(f)
    if (state.get("arch"), state.get("preset")) != (arch, preset):
        raise SystemExit(f"{args.metrics} is of {state.get('arch')}/{state.get('preset')}, the model of {arch}/{preset}")
    if str(state["epoch"]) != meta["graspcaps.epochs"] or f"{state['final']['accuracy']:.4f}" != meta["graspcaps.test_accuracy"]:
        raise SystemExit(f"{args.metrics} (epoch {state['epoch']}, accuracy {state['final']['accuracy']:.4f}) is not the "
                         f"training of {args.onnx} (epoch {meta['graspcaps.epochs']}, accuracy {meta['graspcaps.test_accuracy']})")

    geometry = "graspcaps.geometry" in meta
    if geometry and json.loads(meta["graspcaps.geometry"]) != net.GEOMETRY:
        raise SystemExit(f"{args.onnx}: its geometry inputs {meta['graspcaps.geometry']} are not net.py's {net.GEOMETRY}")
    model = net.build(arch, preset, geometry)
    load_weights(model, {i.name: numpy_helper.to_array(i) for i in m.graph.initializer})
    model.eval()

    fixture = load_file(args.fixture)

    def differences(dtype):
        """Each fixture view's largest difference from the fixture, the network run in `dtype`."""
        net_ = model.to(dtype)
        with torch.no_grad():
            geo = torch.from_numpy(fixture["geometry"]).to(dtype) if geometry else None
            out = net_(torch.from_numpy(fixture["points"]).to(dtype), None, geo)
        names = ("scores", "reconstruction", "quaternion", "quality", "width")
        per = [np.abs(o.double().numpy() - fixture[k]).reshape(len(o), -1).max(axis=1) for k, o in zip(names, out)]
        return np.max(per, axis=0)

    f32 = differences(torch.float32)
    print(f"checkpoint vs the fixture's onnxruntime outputs ({len(f32)} views): max abs difference {f32.max():.2e}")
    if f32.max() > 1e-4:
        # Unfolding the batch norms changes float32 rounding, which can decide a k-NN near-tie on
        # another side than onnxruntime did (export.py's parity check): such a view must match in
        # float64, where no tie is that near.
        f64 = differences(torch.float64)
        model.to(torch.float32)
        bad = [i for i in range(len(f32)) if f32[i] > 1e-4 and f64[i] > 1e-4]
        print(f"  views differing in float32: {[i for i in range(len(f32)) if f32[i] > 1e-4]}; "
              f"in float64 the largest difference {f64.max():.2e}")
        if bad:
            raise SystemExit(f"{args.onnx}: the rebuilt network differs from the fixture by {f32.max():.2e} "
                             f"(views {bad}, in float64 too)")

    state["frozen_batch_norm"] = True
    state["geometry"] = geometry
    state["from_onnx"] = os.path.basename(args.onnx)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, f"{arch}.pt")
    # No optimiser state: train.py starts a fresh Adam from it (--classify-from, or resuming).
    torch.save({"model": model.state_dict(), "opt": None, "state": state}, path)
    print(f"wrote {path}: {arch} ({preset}), epoch {state['epoch']}, batch norms frozen")


if __name__ == "__main__":
    main()
