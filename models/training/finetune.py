"""Fine-tune a shipped model on a lab's own labelled attempts (`graspcaps export-training`).

    python finetune.py --data attempts.safetensors --from ../graspcaps.onnx --out DIR \
        [--replay ../../data-physics.safetensors] [--epochs 3] [--lr 0.000125]

Starts from an exported model (its weights rebuilt as from_onnx.py does, checked against
onnxruntime on the attempts' own views) or a train.py checkpoint, and trains the whole network a
few epochs on the attempts' training logs, each batch mixed with views of the original dataset
(`--replay`, its training split, `--replay-share` of every batch) so the built-in objects are not
forgotten:

- the class from each attempt's label (margin loss for GraspCaps, as train.py);
- the quality only near the executed grasp (within the dataset's association radius of the point its
  approach met): towards the outcome's target there (a success's spread, a failure's 0), since an
  attempt says nothing of the other points;
- for a success, the rotation and width of the points near it pulled to the executed grasp (the set
  loss's cost against that one grasp).

Writes DIR/ARCH.pt, DIR/ARCH.onnx (export.py: the contract in its metadata, which `graspcaps`
checks at load) and DIR/README.md: what it was fine-tuned on and the held-out figures before and
after (class accuracy on the held-out logs' attempts and, with --replay, on the original dataset's
held-out views). Never writes over the model it started from. Trains on a GPU when torch sees one
(`--device` chooses), else on the CPU's cores.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
import onnx
import torch
import torch.nn.functional as F
from onnx import numpy_helper

import from_onnx
import net
import train


def start(path, data):
    """The network and its train.py state from an exported model or a checkpoint."""
    if path.endswith(".onnx"):
        try:
            m = onnx.load(path)
        except Exception as e:  # onnx raises protobuf's DecodeError, or OSError
            raise SystemExit(f"{path}: not a readable ONNX model ({type(e).__name__}: {e})") from None
        meta = {p.key: p.value for p in m.metadata_props}
        if meta.get("graspcaps.format") != "graspcaps-model-1":
            raise SystemExit(f"{path}: not a graspcaps model (format {meta.get('graspcaps.format')!r})")
        if json.loads(meta["graspcaps.classes"]) != net.CLASSES:
            raise SystemExit(f"{path}: its classes {meta['graspcaps.classes']} are not net.py's {net.CLASSES}")
        arch, preset = meta["graspcaps.arch"], meta["graspcaps.preset"]
        geometry = "graspcaps.geometry" in meta
        model = net.build(arch, preset, geometry)
        from_onnx.load_weights(model, {i.name: numpy_helper.to_array(i) for i in m.graph.initializer})
        model.eval()
        check_against_onnx(model, path, data)
        state = {"epoch": int(meta["graspcaps.epochs"]), "history": [], "arch": arch, "preset": preset,
                 "geometry": geometry, "frozen_batch_norm": True}
        return model, state
    try:
        ck = torch.load(path, map_location="cpu", weights_only=False)
        state = ck["state"]
    except Exception as e:  # not a pickle, cut off, or not train.py's checkpoint
        raise SystemExit(f"{path}: not a train.py checkpoint or an .onnx model ({type(e).__name__}: {e})") from None
    model = net.build(state["arch"], state["preset"], state.get("geometry", False))
    model.load_state_dict(ck["model"])
    return model, dict(state)


def check_against_onnx(model, path, data):
    """The rebuilt network gives the export's outputs on two of the attempts' views."""
    import onnxruntime as ort

    sess = ort.InferenceSession(path)
    feeds = {"points": data["points"][:2].numpy()}
    geo = data["geometry"][:2] if model.geometry else None
    if model.geometry:
        feeds["geometry"] = geo.numpy()
    want = dict(zip([o.name for o in sess.get_outputs()], sess.run(None, feeds)))
    with torch.no_grad():
        scores, *_ = model(data["points"][:2], None, geo)
    worst = float(np.abs(scores.numpy() - want["scores"]).max())
    if worst > 1e-4:
        raise SystemExit(f"{path}: the rebuilt network differs from the export by {worst:.2e}")


def near_executed(points, scale, executed_point, radius):
    """[B, N]: the points within `radius` metres of each view's executed point."""
    at = torch.gather(points, 1, executed_point.clamp(min=0)[:, None, None].expand(-1, 1, 3))
    return (torch.linalg.norm(points - at, dim=-1) * scale[:, None]) <= radius


def attempt_loss(quat, quality, width, batch, radius):
    """Quality towards the outcome's target near the executed grasp; for successes, the rotation
    and width there pulled to it (module doc)."""
    near = near_executed(batch["points"], batch["scale"], batch["executed_point"], radius).float()
    bce = F.binary_cross_entropy(quality.clamp(1e-6, 1 - 1e-6), batch["quality"], reduction="none")
    l_quality = (bce * near).sum() / near.sum().clamp(min=1.0)
    g = batch["executed_grasp"][:, None, :]
    cost = train.set_costs(quat, width, g)[..., 0]
    ok = near * batch["outcome"][:, None].float()
    l_grasp = (cost * ok).sum() / ok.sum().clamp(min=1.0)
    return l_quality + l_grasp


def take(d, idx):
    return {k: v[idx] for k, v in d.items()}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True, help="`graspcaps export-training` output")
    ap.add_argument("--from", dest="source", required=True, help="the model to start from: ONNX or a train.py checkpoint")
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--replay", help="the original dataset (format 3): its training views mixed into every batch")
    ap.add_argument("--replay-share", type=float, default=0.5)
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--lr", type=float, default=0.000125)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--device", default=None, help="torch device (default: cuda when a GPU is there, else cpu)")
    args = ap.parse_args()
    try:
        device = torch.device(args.device or ("cuda" if torch.cuda.is_available() else "cpu"))
    except RuntimeError as e:
        raise SystemExit(f"--device {args.device}: not a torch device ({e})") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit(f"--device {args.device}: torch sees no GPU here; leave --device out to use the CPU")
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    data, meta = train.load(args.data)
    if meta.get("format") != train.ATTEMPTS_FORMAT:
        raise SystemExit(f"{args.data}: format {meta.get('format')!r}; finetune.py trains on {train.ATTEMPTS_FORMAT} "
                         "(`graspcaps export-training`)")
    if json.loads(meta["classes"]) != net.CLASSES:
        raise SystemExit(f"{args.data}: its classes {meta['classes']} are not the model's {net.CLASSES}")
    radius = float(meta["assoc_radius_m"])
    model, state = start(args.source, data)
    arch = state["arch"]
    out_onnx = os.path.join(args.out, f"{arch}.onnx")
    if os.path.exists(out_onnx) and os.path.samefile(out_onnx, args.source):
        raise SystemExit(f"{args.out}: would write over {args.source}, the model it starts from; choose another --out")

    train_set = train.subset(data, data["split"] == 0)
    test_set = train.subset(data, data["split"] == 1)
    if train_set["label"].shape[0] == 0:
        raise SystemExit(f"{args.data}: no training attempts (every log is held out)")
    replay_train = replay_test = None
    if args.replay:
        r, replay_meta = train.load(args.replay)
        if replay_meta.get("format") != train.DATASET_FORMAT:
            raise SystemExit(f"{args.replay}: format {replay_meta.get('format')!r}; --replay takes the original "
                             f"dataset, format {train.DATASET_FORMAT} (`graspcaps dataset`)")
        if json.loads(replay_meta["classes"]) != net.CLASSES:
            raise SystemExit(f"{args.replay}: its classes {replay_meta['classes']} are not the model's {net.CLASSES}")
        if model.geometry:
            r = train.with_geometry(r)
        keep = ("points", "label", "scale", "quality", "grasps", "grasp_point", "geometry", "pile", "split")
        r = {k: v for k, v in r.items() if k in keep}
        replay_train = train.subset(r, r["split"] == 0)
        replay_test = train.subset(r, r["split"] == 1)
    os.makedirs(args.out, exist_ok=True)
    # On a GPU when one is there: the network and every set (small: a few hundred attempts and the
    # replay views) moved once; the checks against the ONNX above ran on the CPU.
    model = model.to(device)
    to = lambda d: None if d is None else {k: v.to(device) for k, v in d.items()}
    train_set, test_set, replay_train, replay_test = map(to, (train_set, test_set, replay_train, replay_test))

    def figures():
        out = {}
        if test_set["label"].shape[0]:
            out["attempts"] = train.evaluate(model, test_set, radius, labelled=True)
        if replay_test is not None:
            out["replay"] = train.evaluate(model, replay_test, radius, labelled=True)
        return out

    before = figures()
    frozen = state.get("frozen_batch_norm")
    opt = torch.optim.Adam(model.parameters(), lr=args.lr)
    n = train_set["label"].shape[0]
    own = max(1, round(args.batch * (1 - args.replay_share))) if replay_train is not None else args.batch
    t0 = time.time()
    for epoch in range(args.epochs):
        model.train()
        if frozen:
            for m in model.modules():
                if isinstance(m, (torch.nn.BatchNorm1d, torch.nn.BatchNorm2d)):
                    m.eval()
        perm = torch.from_numpy(rng.permutation(n)).to(device)
        total, steps = 0.0, 0
        for i in range(0, n, own):
            idx = perm[i : i + own]
            b = take(train_set, idx)
            pts = b["points"] + torch.clamp(torch.randn_like(b["points"]) * 0.0025, -0.005, 0.005)
            scores, recon, quat, quality, width = model(pts, b["label"], b["geometry"] if model.geometry else None)
            loss = train.class_loss(arch, scores, b["label"]) + train.BETA * F.mse_loss(recon, b["points"])
            loss = loss + attempt_loss(quat, quality, width, b, radius)
            if replay_train is not None:
                ridx = torch.from_numpy(rng.choice(replay_train["label"].shape[0], args.batch - own)).to(device)
                rb = take(replay_train, ridx)
                rs, rr, rq, rqual, rw = model(rb["points"], rb["label"], rb["geometry"] if model.geometry else None)
                sets = train.point_sets(rb["points"], rb["scale"], rb["grasp_point"], radius)
                loss = loss + train.class_loss(arch, rs, rb["label"]) + train.BETA * F.mse_loss(rr, rb["points"])
                loss = loss + train.set_loss(rq, rqual, rw, rb["quality"], sets, rb["grasps"])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total, steps = total + loss.item(), steps + 1
        print(f"epoch {epoch + 1}/{args.epochs} on {device}: loss {total / max(steps, 1):.4f}, {time.time() - t0:.0f} s",
              flush=True)
        state["history"].append({"epoch": state["epoch"] + 1, "phase": "finetune", "loss": total / max(steps, 1),
                                 "lr": args.lr, "data": os.path.basename(args.data)})
        state["epoch"] += 1
    after = figures()
    final = after.get("attempts") or after.get("replay") or train.evaluate(model, train_set, radius)
    state.update({"final": final, "train_samples": n, "finetuned_from": os.path.basename(args.source),
                  "finetune": {"data": os.path.basename(args.data), "attempts": n, "replay": args.replay and os.path.basename(args.replay),
                               "replay_share": args.replay_share, "epochs": args.epochs, "seconds": time.time() - t0,
                               "device": str(device),
                               "before": before, "after": after}})
    ckpt = os.path.join(args.out, f"{arch}.pt")
    torch.save({"model": {k: v.cpu() for k, v in model.state_dict().items()}, "opt": None, "state": state}, ckpt)
    here = os.path.dirname(os.path.abspath(__file__))
    subprocess.run([sys.executable, os.path.join(here, "export.py"), "--checkpoint", ckpt, "--data", args.data,
                    "--out", out_onnx, "--fixture", os.path.join(args.out, f"{arch}-parity.safetensors")], check=True)
    with open(os.path.join(args.out, f"{arch}-metrics.json"), "w") as f:
        json.dump(state, f, indent=1)
    card(args, state, os.path.join(args.out, "README.md"))
    print(f"wrote {out_onnx}")


def card(args, state, path):
    """The fine-tune's card section: what it trained on and the held-out figures before and after."""
    ft = state["finetune"]
    pct = lambda r: "-" if r is None else f"{100 * r['accuracy']:.1f}% of {r['samples']}"
    lines = [f"# {state['arch']} fine-tuned from `{state['finetuned_from']}`\n",
             f"`finetune.py`: {ft['epochs']} epochs on {ft['attempts']} training attempts of `{ft['data']}`"
             + (f", each batch {100 * ft['replay_share']:.0f}% views of `{ft['replay']}`" if ft["replay"] else "")
             + f", lr {args.lr}; {ft['seconds'] / 60:.1f} min on {ft.get('device', 'cpu')}.\n",
             "| held-out | class accuracy before | after |", "|---|---|---|"]
    for key, name in (("attempts", "attempts of the held-out logs"), ("replay", "original dataset's held-out views")):
        if key in ft["before"]:
            lines.append(f"| {name} | {pct(ft['before'][key])} | {pct(ft['after'].get(key))} |")
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
