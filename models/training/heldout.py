"""Held-out figures of a checkpoint on a dataset (train.py's evaluation, without training): what a
model trained on one dataset scores on another's held-out views (e.g. pile views cut another way, or
a --no-labels file's many pile views: classification only).

    python heldout.py CKPT DATA [--threads N] > figures.json
"""

import argparse
import json
import os

import torch

import net
import train


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoint")
    ap.add_argument("data")
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    data, meta = train.load(args.data)
    test = train.subset(data, data["split"] == 1)
    ck = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    state = ck["state"]
    if state.get("geometry"):
        test = train.with_geometry(test)
    model = net.build(state["arch"], state["preset"], state.get("geometry", False))
    model.load_state_dict(ck["model"])
    out = train.evaluate(model, test, float(meta["assoc_radius_m"]), labelled=train.labelled(meta))
    out.update(checkpoint=args.checkpoint, arch=state["arch"], data=os.path.basename(args.data), pile_segmentation=meta.get("pile_segmentation"),
               labels=meta.get("labels", "executed"))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
