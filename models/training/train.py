"""Train GraspCaps or its baseline on a graspcaps dataset (safetensors), sequentially as in the
paper: classification first (margin + reconstruction loss), then grasping with the feature and
capsule modules frozen. Checkpoints after every epoch and resumes from the last one.

    python train.py --data DATASET --arch graspcaps|baseline --preset cpu|paper --out DIR

Deviations from the paper, and why, are in models/README.md.
"""

import argparse
import json
import math
import os
import time

import numpy as np
import torch
import torch.nn.functional as F
from safetensors.numpy import load_file

import net

BETA = 0.0005  # reconstruction weight
ALPHA = 0.001  # width weight (width error in millimetres)
M_PLUS, M_MINUS, LAMBDA = 0.9, 0.1, 0.5

# Epochs per phase for each preset (classification, grasping), and the learning rate.
SCHEDULE = {"paper": (300, 200, 1e-5), "cpu": (4, 8, 1e-3)}
# Test samples evaluated after each epoch (all of them after the last).
EVAL_EVERY_EPOCH = 320


def margin_loss(scores, labels):
    t = F.one_hot(labels, len(net.CLASSES)).float()
    loss = t * F.relu(M_PLUS - scores) ** 2 + LAMBDA * (1 - t) * F.relu(scores - M_MINUS) ** 2
    return loss.sum(dim=1).mean()


def class_loss(arch, scores, labels):
    if arch == "graspcaps":
        return margin_loss(scores, labels)
    return F.nll_loss(torch.log(scores + 1e-8), labels)


def rotate_pi_about_z(q):
    """q * (0, 0, 1, 0): the same grasp turned 180 degrees about the gripper's approach axis."""
    x, y, z, w = q.unbind(-1)
    return torch.stack((y, -x, w, -z), dim=-1)


def rotation_loss(q_true, q_pred):
    a = 1 - (q_true * q_pred).sum(-1).abs()
    b = 1 - (rotate_pi_about_z(q_true) * q_pred).sum(-1).abs()
    return torch.minimum(a, b)


def grasp_loss(quat, quality, width, t_quat, t_quality, t_width):
    l_quality = (quality - t_quality) ** 2
    l_width = ((width - t_width) * 1000.0) ** 2
    return (l_quality + t_quality * (rotation_loss(t_quat, quat) + ALPHA * l_width)).mean()


def angle_between(q_true, q_pred):
    """Rotation angle (degrees) between grasps, up to the 180-degree symmetry."""
    d = torch.maximum((q_true * q_pred).sum(-1).abs(), (rotate_pi_about_z(q_true) * q_pred).sum(-1).abs())
    return torch.rad2deg(2 * torch.acos(d.clamp(max=1.0)))


def grasp_hits(quat, quality, width, t_quat, t_quality, t_width):
    """Grasp accuracy (models/README.md): at the point the network rates best, the target quality
    is at least 0.3, the rotation within 30 degrees (up to symmetry) and the width within 1 cm."""
    best = quality.argmax(dim=1)
    pick = lambda t: t[torch.arange(t.shape[0]), best]
    ok = (pick(t_quality) >= 0.3) & (angle_between(pick(t_quat), pick(quat)) <= 30.0) & ((pick(width) - pick(t_width)).abs() <= 0.01)
    return ok


def load(path):
    d = load_file(path)
    tensors = {k: torch.from_numpy(v.copy()) for k, v in d.items()}
    return tensors


def subset(t, mask):
    return {k: v[mask] for k, v in t.items()}


def evaluate(model, data, batch=32):
    model.eval()
    n = data["label"].shape[0]
    correct, hits, confusion = 0, 0, np.zeros((len(net.CLASSES),) * 2, dtype=np.int64)
    with torch.no_grad():
        for i in range(0, n, batch):
            sl = slice(i, i + batch)
            scores, _, quat, quality, width = model(data["points"][sl])
            pred = scores.argmax(dim=1)
            lab = data["label"][sl]
            correct += (pred == lab).sum().item()
            for t, p in zip(lab.tolist(), pred.tolist()):
                confusion[t, p] += 1
            hits += grasp_hits(quat, quality, width, data["quaternion"][sl], data["quality"][sl], data["width"][sl]).sum().item()
    return {"accuracy": correct / max(n, 1), "grasp_accuracy": hits / max(n, 1), "confusion": confusion.tolist(), "samples": n}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--arch", choices=["graspcaps", "baseline"], default="graspcaps")
    ap.add_argument("--preset", choices=list(net.PRESETS), default=None, help="default: paper on a GPU, cpu otherwise")
    ap.add_argument("--out", required=True, help="checkpoint directory")
    ap.add_argument("--epochs", type=int, nargs=2, default=None, metavar=("CLASSIFY", "GRASP"))
    ap.add_argument("--train-limit", type=int, default=None, help="use at most this many training samples")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args()

    device = "cuda" if torch.cuda.is_available() else "cpu"
    preset = args.preset or ("paper" if device == "cuda" else "cpu")
    e1, e2, lr = SCHEDULE[preset]
    if args.epochs:
        e1, e2 = args.epochs
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    data = load(args.data)
    train = subset(data, data["split"] == 0)
    test = subset(data, data["split"] == 1)
    if args.train_limit and train["label"].shape[0] > args.train_limit:
        keep = torch.from_numpy(np.sort(rng.choice(train["label"].shape[0], args.train_limit, replace=False)))
        train = subset(train, keep)
    train = {k: v.to(device) for k, v in train.items()}
    test = {k: v.to(device) for k, v in test.items()}

    os.makedirs(args.out, exist_ok=True)
    ckpt_path = os.path.join(args.out, f"{args.arch}.pt")
    model = net.build(args.arch, preset).to(device)
    state = {"epoch": 0, "history": []}
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    if os.path.exists(ckpt_path):
        ck = torch.load(ckpt_path, map_location=device, weights_only=False)
        model.load_state_dict(ck["model"])
        state = ck["state"]
        if state["epoch"] < e1:
            opt.load_state_dict(ck["opt"])
        print(f"resumed {ckpt_path} at epoch {state['epoch']}")

    n = train["label"].shape[0]
    print(f"{args.arch} ({preset}) on {device}: {n} train, {test['label'].shape[0]} test samples; epochs {e1} + {e2}; lr {lr}")
    for epoch in range(state["epoch"], e1 + e2):
        grasping = epoch >= e1
        if grasping and epoch == e1 or (grasping and "grasp_opt" not in state):
            for m in model.trunk():
                for p in m.parameters():
                    p.requires_grad_(False)
            opt = torch.optim.Adam(model.heads.parameters(), lr=lr)
            state["grasp_opt"] = True
            if os.path.exists(ckpt_path) and epoch > e1:
                opt.load_state_dict(torch.load(ckpt_path, map_location=device, weights_only=False)["opt"])
        model.train()
        for m in model.trunk() if grasping else []:
            m.eval()  # frozen: batch-norm statistics stay as trained
        perm = torch.from_numpy(rng.permutation(n)).to(device)
        t0, total, steps = time.time(), 0.0, 0
        for i in range(0, n - args.batch + 1, args.batch):
            idx = perm[i : i + args.batch]
            pts = train["points"][idx]
            noise = torch.clamp(torch.randn_like(pts) * 0.0025, -0.005, 0.005)
            labels = train["label"][idx]
            scores, recon, quat, quality, width = model(pts + noise, labels)
            loss = class_loss(args.arch, scores, labels) + BETA * F.mse_loss(recon, pts)
            if grasping:
                loss = loss + grasp_loss(quat, quality, width, train["quaternion"][idx], train["quality"][idx], train["width"][idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item()
            steps += 1
        last = epoch + 1 == e1 + e2
        dt = time.time() - t0
        metrics = evaluate(model, test if last else subset(test, torch.linspace(0, test["label"].shape[0] - 1, min(EVAL_EVERY_EPOCH, test["label"].shape[0])).long()))
        state["epoch"] = epoch + 1
        state["history"].append({"epoch": epoch + 1, "phase": "grasp" if grasping else "classify", "loss": total / max(steps, 1),
                                 "seconds": dt, "test_accuracy": metrics["accuracy"], "test_grasp_accuracy": metrics["grasp_accuracy"]})
        state["preset"], state["arch"], state["train_samples"] = preset, args.arch, n
        state["final"] = metrics
        torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "state": state}, ckpt_path)
        print(f"epoch {epoch + 1}/{e1 + e2} {'grasp' if grasping else 'classify'}: loss {total / max(steps, 1):.4f}, "
              f"test accuracy {metrics['accuracy']:.3f}, grasp accuracy {metrics['grasp_accuracy']:.3f}, {dt:.0f} s ({dt / max(steps, 1):.2f} s/step)",
              flush=True)
    with open(os.path.join(args.out, f"{args.arch}-metrics.json"), "w") as f:
        json.dump(state, f, indent=1)


if __name__ == "__main__":
    main()
