"""Breaks the held-out grasp accuracy (train.grasp_hits, defined in models/README.md) down into
its three tests, and sets it against references, so the figure can be read:

- at the point the network rates best: how often the target quality there is at least 0.3, the
  rotation is within 30 degrees and the width within 1 cm, each on its own, and the median
  rotation and width errors;
- at the point the dataset rates best (an oracle for the choice of point): how often the
  network's rotation and width there pass, which separates choosing the point from predicting
  the grasp at it;
- chance: a uniformly random rotation passes the 30-degree test (with the 180-degree symmetry)
  this often (Monte Carlo, seeded).

    python breakdown.py --checkpoint ckpt/graspcaps.pt --data DATASET --json ckpt/graspcaps-breakdown.json
"""

import argparse
import json

import numpy as np
import torch

import net
import train


def chance_rotation(trials=200_000, seed=0):
    """Share of uniformly random rotations within 30 degrees of a fixed one, up to the symmetry."""
    g = torch.Generator().manual_seed(seed)
    q = torch.nn.functional.normalize(torch.randn(trials, 4, generator=g), dim=-1)
    target = torch.tensor([0.0, 0.0, 0.0, 1.0]).expand(trials, 4)
    return (train.angle_between(target, q) <= 30.0).double().mean().item()


def breakdown(model, test, batch=32):
    model.eval()
    rows = {k: [] for k in ("quality_ok", "rotation_ok", "width_ok", "hit", "angle", "width_err_mm", "oracle_rotation_ok", "oracle_width_ok", "oracle_angle")}
    n = test["label"].shape[0]
    with torch.no_grad():
        for i in range(0, n, batch):
            sl = slice(i, i + batch)
            _, _, quat, quality, width = model(test["points"][sl])
            tq, tqual, tw = test["quaternion"][sl], test["quality"][sl], test["width"][sl]
            at = lambda t, idx: t[torch.arange(t.shape[0]), idx]
            best = quality.argmax(dim=1)
            angle = train.angle_between(at(tq, best), at(quat, best))
            werr = (at(width, best) - at(tw, best)).abs()
            rows["quality_ok"].append(at(tqual, best) >= 0.3)
            rows["rotation_ok"].append(angle <= 30.0)
            rows["width_ok"].append(werr <= 0.01)
            rows["hit"].append(train.grasp_hits(quat, quality, width, tq, tqual, tw))
            rows["angle"].append(angle)
            rows["width_err_mm"].append(werr * 1000.0)
            oracle = tqual.argmax(dim=1)
            oangle = train.angle_between(at(tq, oracle), at(quat, oracle))
            rows["oracle_rotation_ok"].append(oangle <= 30.0)
            rows["oracle_width_ok"].append((at(width, oracle) - at(tw, oracle)).abs() <= 0.01)
            rows["oracle_angle"].append(oangle)
    r = {k: torch.cat(v).double() for k, v in rows.items()}
    share = lambda k: r[k].mean().item()
    return {
        "samples": n,
        "grasp_accuracy": share("hit"),
        "chosen_quality_ok": share("quality_ok"),
        "chosen_rotation_ok": share("rotation_ok"),
        "chosen_width_ok": share("width_ok"),
        "chosen_median_angle_deg": r["angle"].median().item(),
        "chosen_median_width_error_mm": r["width_err_mm"].median().item(),
        "oracle_rotation_ok": share("oracle_rotation_ok"),
        "oracle_width_ok": share("oracle_width_ok"),
        "oracle_median_angle_deg": r["oracle_angle"].median().item(),
        "chance_rotation_ok": chance_rotation(),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--json", required=True)
    args = ap.parse_args()
    ck = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    state = ck["state"]
    model = net.build(state["arch"], state["preset"])
    model.load_state_dict(ck["model"])
    data = train.load(args.data)
    test = train.subset(data, data["split"] == 1)
    out = {"arch": state["arch"], "preset": state["preset"], **breakdown(model, test)}
    recorded = state["final"]["grasp_accuracy"]
    if abs(out["grasp_accuracy"] - recorded) > 1e-9:
        raise SystemExit(f"grasp accuracy {out['grasp_accuracy']} differs from the recorded {recorded}")
    with open(args.json, "w") as f:
        json.dump(out, f, indent=1)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
