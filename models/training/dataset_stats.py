"""Figures of a graspcaps dataset for the model card: per class, the views, how many have a
grasp that held, the grasps executed and held, and the mean quality target.

    python dataset_stats.py DATASET --json logs/dataset-stats.json
"""

import argparse
import json

import numpy as np
from safetensors import safe_open
from safetensors.numpy import load_file

import net


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("--json", required=True)
    args = ap.parse_args()
    with safe_open(args.data, "np") as f:
        meta = f.metadata() or {}
    d = load_file(args.data)
    executed, held = d["executed"][:, 0], d["executed"][:, 1]
    out = {"format": meta.get("format"), "seed": meta.get("seed"), "views": int(len(d["label"])),
           "train_views": int((d["split"] == 0).sum()), "test_views": int((d["split"] == 1).sum()),
           "train_objects": int(len(set(d["object"][d["split"] == 0].tolist()))),
           "test_objects": int(len(set(d["object"][d["split"] == 1].tolist()))),
           "executed": int(executed.sum()), "held": int(held.sum()), "classes": [],
           "pile_views": int(d["pile"].sum()) if "pile" in d else 0,
           "pile_segmentation": meta.get("pile_segmentation")}
    for c, name in enumerate(net.CLASSES):
        m = d["label"] == c
        out["classes"].append({
            "class": name, "views": int(m.sum()), "views_with_a_hold": int((held[m] > 0).sum()),
            "executed": int(executed[m].sum()), "held": int(held[m].sum()),
            "mean_quality": float(d["quality"][m].mean()),
            "points_with_quality": float((d["quality"][m] > 0).mean()),
        })
    with open(args.json, "w") as f:
        json.dump(out, f, indent=1)
    print(json.dumps({k: v for k, v in out.items() if k != "classes"}))


if __name__ == "__main__":
    main()
