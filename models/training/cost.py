"""Measures what a network preset costs on this machine: FLOPs per sample of a forward pass (the
training form of net.py and the factored inference form export.py writes) and of a training step
(forward + backward, classification phase), and the wall time of batch-16 training steps.

    python cost.py --preset paper [--threads 2] [--steps 3] [--json OUT.json] [--scratch-checkpoint OUT.pt]

FLOPs are counted by torch.utils.flop_counter (matrix products and convolutions, 2 per
multiply-add; element-wise ops, top-k and gathers are not counted). --scratch-checkpoint writes
the randomly initialised network in train.py's checkpoint format, for timing an export of that
size; it is never a model to ship (its metrics are recorded as NaN).
"""

import argparse
import copy
import json
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

import export
import net
import train


def flops(fn):
    counter = FlopCounterMode(display=False)
    with counter:
        fn()
    return counter.get_total_flops()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="paper", choices=sorted(net.PRESETS))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--scratch-checkpoint")
    ap.add_argument("--json", help="also write the figures to this file (card.py reads it)")
    args = ap.parse_args()
    torch.manual_seed(0)
    torch.set_num_threads(args.threads)

    model = net.GraspCaps(args.preset)
    pts = torch.rand(args.batch, net.POINTS, 3) * 2 - 1
    labels = torch.randint(0, len(net.CLASSES), (args.batch,))
    params = sum(p.numel() for p in model.parameters())

    model.eval()
    with torch.no_grad():
        forward = flops(lambda: model(pts[:1]))
        factored = export.Exported(copy.deepcopy(model)).eval()
        inference = flops(lambda: factored(pts[:1]))

    model.train()
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)

    def step():
        opt.zero_grad()
        scores, recon, quat, quality, width = model(pts, labels)
        loss = train.margin_loss(scores, labels) + train.BETA * ((recon - pts) ** 2).sum(dim=(1, 2)).mean()
        loss.backward()
        opt.step()

    per_step = flops(step) / args.batch
    times = []
    for _ in range(args.steps):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    print(f"preset {args.preset}: {params / 1e6:.2f} M parameters")
    print(f"forward pass, training form: {forward / 1e9:.2f} GFLOP per sample")
    print(f"forward pass, factored inference form (export.py): {inference / 1e9:.2f} GFLOP per sample")
    print(f"training step (forward + backward): {per_step / 1e9:.2f} GFLOP per sample")
    print(
        f"batch-{args.batch} training step on {args.threads} threads: median {np.median(times):.2f} s "
        f"of {args.steps} ({np.median(times) / args.batch * 1e3:.0f} ms per sample)"
    )
    if args.json:
        figures = dict(
            preset=args.preset, parameters=params, threads=args.threads, batch=args.batch,
            forward_gflop=forward / 1e9, inference_gflop=inference / 1e9, train_step_gflop=per_step / 1e9,
            step_seconds=float(np.median(times)), steps=args.steps, torch=torch.__version__,
        )
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=1)
    if args.scratch_checkpoint:
        nan = float("nan")
        state = dict(epoch=0, arch="graspcaps", preset=args.preset, train_samples=0,
                     final=dict(accuracy=nan, grasp_accuracy=nan, confusion=[], samples=0))
        torch.save({"model": model.state_dict(), "state": state}, args.scratch_checkpoint)
        print(f"wrote {args.scratch_checkpoint} (random weights: for timing only)")


if __name__ == "__main__":
    main()
