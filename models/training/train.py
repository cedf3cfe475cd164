"""Train GraspCaps or its baseline on a graspcaps dataset (safetensors), sequentially as in the
paper: classification first (margin + reconstruction loss), then grasping with the feature and
capsule modules frozen. Checkpoints after every epoch and resumes from the last one.

    python train.py --data DATASET --arch graspcaps|baseline --preset cpu|paper --out DIR

Runs unchanged under torchrun for data-parallel training (DDP; gloo on CPU, NCCL on CUDA):

    torchrun --nproc-per-node 2 train.py --data DATASET --arch graspcaps --out DIR

Each process takes its share of every epoch's batches (the global batch stays --batch); process 0
evaluates, checkpoints and prints.

The grasp loss (--grasp-loss set, the default) learns the execution-test labels of dataset format 4
(docs/dataset.md) without averaging their modes: binary cross-entropy on the per-point quality
target, and for every point the smallest rotation-plus-width error over the passing grasps whose
surface point lies within the dataset's association radius (up to the gripper's half turn about its
approach), weighted by the point's target quality. --grasp-loss paper is the paper's loss on the
per-point targets (squared quality error + quality-weighted rotation and width error) for comparison.
Deviations from the paper, and why, are in models/README.md.

The two phases may train on different files of one object split (the same objects, seed and train
share, so held-out objects stay unseen): the classification epochs on a file of views only
(`graspcaps dataset --no-labels`: no grasps executed, so many more views for the time, most of them
inside piles) with `--epochs C 0`, then the grasping epochs on a labelled file, resuming the same
--out with `--epochs C G`. Each epoch's record names the file it trained on and was evaluated on.
A run started from another run's network (--classify-from, --grasp-from) must use that run's split
seed and train share too, or it stops before training: another seed holds out other objects, so the
objects the network was measured on would be trained on.

--geometry trains a GraspCaps that also takes the segment's metric geometry (net.segment_geometry,
computed from each view's points, centre and scale; the simulator's table is z = 0). With
--classify-from a checkpoint without geometry it starts as that network (net.widen: zero weights for
the new inputs); the standardisation statistics come from the training views.
"""

import argparse
import json
import math
import os
import time

import numpy as np
import torch
import torch.distributed as dist
import torch.nn.functional as F
from safetensors import safe_open
from safetensors.numpy import load_file

import net

BETA = 0.0005  # reconstruction weight
ALPHA = 0.001  # width weight of the paper's loss (squared width error in millimetres)
SET_WIDTH = 0.003  # width weight of the set loss (absolute width error in millimetres)
DATASET_FORMAT = "graspcaps-dataset-4"
# A lab's labelled attempts (`graspcaps export-training`): the same layout, plus each view's outcome,
# its geometry (against the table perception found) and its executed grasp (docs/dataset.md).
ATTEMPTS_FORMAT = "graspcaps-attempts-1"
M_PLUS, M_MINUS, LAMBDA = 0.9, 0.1, 0.5

# Epochs per phase for each preset (classification, grasping), and the learning rate.
from presets import SCHEDULE  # noqa: E402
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
    """The paper's grasp loss on per-point targets (equation 2)."""
    l_quality = (quality - t_quality) ** 2
    l_width = ((width - t_width) * 1000.0) ** 2
    return (l_quality + t_quality * (rotation_loss(t_quat, quat) + ALPHA * l_width)).mean()


def point_sets(points, scale, grasp_point, radius):
    """Which kept grasps label which points: [B, N, G], true where grasp g's surface point lies
    within `radius` metres of point i."""
    gp = grasp_point.clamp(min=0)
    gpos = torch.gather(points, 1, gp[..., None].expand(-1, -1, 3))
    d = torch.cdist(points, gpos) * scale[:, None, None]
    return (grasp_point >= 0)[:, None, :] & (d <= radius)


def set_costs(quat, width, grasps):
    """Rotation (up to the half turn about the approach) plus width error of every point's
    prediction against every kept grasp: [B, N, G]."""
    q_t = grasps[..., :4]
    dot = torch.einsum("bnc,bgc->bng", quat, q_t).abs()
    dot_flip = torch.einsum("bnc,bgc->bng", quat, rotate_pi_about_z(q_t)).abs()
    rot = 1 - torch.maximum(dot, dot_flip)
    w_err = (width[:, :, None] - grasps[..., 4][:, None, :]).abs() * 1000.0
    return rot + SET_WIDTH * w_err


def set_loss(quat, quality, width, t_quality, sets, grasps):
    """BCE on the quality target, plus the quality-weighted minimum set cost (module doc)."""
    l_quality = F.binary_cross_entropy(quality.clamp(1e-6, 1 - 1e-6), t_quality)
    cost = set_costs(quat, width, grasps).masked_fill(~sets, float("inf"))
    best = cost.min(dim=-1).values
    has = sets.any(dim=-1)
    w = t_quality * has
    l_set = (torch.where(has, best, torch.zeros_like(best)) * w).sum() / w.sum().clamp(min=1.0)
    return l_quality + l_set


def angle_between(q_true, q_pred):
    """Rotation angle (degrees) between grasps, up to the 180-degree symmetry."""
    d = torch.maximum((q_true * q_pred).sum(-1).abs(), (rotate_pi_about_z(q_true) * q_pred).sum(-1).abs())
    return torch.rad2deg(2 * torch.acos(d.clamp(max=1.0)))


def grasp_hits(quat, quality, width, sets, grasps):
    """Label agreement (models/README.md): at the point the network rates best, some passing
    grasp of the dataset labels the point, within 30 degrees of the predicted rotation (up to the
    half turn) and 1 cm of the predicted width. A cheap per-epoch figure; `graspcaps evaluate`
    measures what matters, the execution test."""
    best = quality.argmax(dim=1)
    rows = torch.arange(quat.shape[0])
    q = quat[rows, best][:, None, :].expand(-1, grasps.shape[1], -1)
    ang = angle_between(grasps[..., :4], q)
    w_ok = (width[rows, best][:, None] - grasps[..., 4]).abs() <= 0.01
    ok = sets[rows, best] & (ang <= 30.0) & w_ok
    return ok.any(dim=-1)


def load(path):
    try:
        with safe_open(path, "np") as f:
            meta = f.metadata() or {}
    except Exception as e:  # safetensors raises its own error types for a damaged header
        raise SystemExit(f"{path}: not a readable dataset file: cut off or damaged (safetensors: {e})") from None
    if meta.get("format") not in (DATASET_FORMAT, ATTEMPTS_FORMAT):
        raise SystemExit(f"{path}: dataset format {meta.get('format')!r}, but train.py reads {DATASET_FORMAT} "
                         f"(`graspcaps dataset`) and {ATTEMPTS_FORMAT} (`graspcaps export-training`); regenerate it")
    try:
        d = load_file(path)
    except Exception as e:  # a header that promises more bytes than the file holds
        raise SystemExit(f"{path}: its tensors cannot be read (safetensors: {e}); the file may be cut off") from None
    tensors = {k: torch.from_numpy(v.copy()) for k, v in d.items()}
    return tensors, meta


def labelled(meta):
    """Whether a dataset's views carry grasp labels (not a `graspcaps dataset --no-labels` file)."""
    return meta.get("labels", "executed") == "executed"


def subset(t, mask):
    return {k: v[mask] for k, v in t.items()}


def with_geometry(data):
    """Adds each view's segment geometry (metres: the points scaled back and moved to their centre),
    unless the file has it (an export of real attempts: measured against the table perception found,
    not the simulator's z = 0)."""
    if "geometry" in data:
        return data
    metres = data["points"].double() * data["scale"].double()[:, None, None] + data["centre"].double()[:, None, :]
    data["geometry"] = torch.cat([net.segment_geometry(metres[i : i + 4096]) for i in range(0, len(metres), 4096)]).float()
    return data


def forward(model, data, idx, points=None, target=None):
    """The model on views `idx` of `data` (their points, or `points` in their place)."""
    pts = data["points"][idx] if points is None else points
    takes = getattr(model, "module", model).geometry  # through DDP's wrapper
    return model(pts, target, data["geometry"][idx] if takes else None)


def evaluate(model, data, radius, batch=32, labelled=True):
    """Held-out figures; with the dataset's `pile` flags, also for the isolated and the pile views
    separately (`scenarios`). Without labels (a --no-labels file) the label agreement is None."""
    model.eval()
    n = data["label"].shape[0]
    correct, hits, confusion = 0, 0, np.zeros((len(net.CLASSES),) * 2, dtype=np.int64)
    right, hit_at = [], []
    with torch.no_grad():
        for i in range(0, n, batch):
            sl = slice(i, i + batch)
            scores, _, quat, quality, width = forward(model, data, sl)
            pred = scores.argmax(dim=1)
            lab = data["label"][sl]
            correct += (pred == lab).sum().item()
            right += (pred == lab).tolist()
            for t, p in zip(lab.tolist(), pred.tolist()):
                confusion[t, p] += 1
            sets = point_sets(data["points"][sl], data["scale"][sl], data["grasp_point"][sl], radius)
            h = grasp_hits(quat, quality, width, sets, data["grasps"][sl])
            hits += h.sum().item()
            hit_at += h.tolist()
    out = {"accuracy": correct / max(n, 1), "grasp_accuracy": hits / max(n, 1) if labelled else None,
           "confusion": confusion.tolist(), "samples": n}
    if "pile" in data:
        pile = data["pile"].cpu().tolist()
        out["scenarios"] = {}
        for name, flag in (("isolated", 0), ("pile", 1)):
            idx = [i for i in range(n) if pile[i] == flag]
            if idx:
                out["scenarios"][name] = {"samples": len(idx), "accuracy": sum(right[i] for i in idx) / len(idx),
                                          "grasp_accuracy": sum(hit_at[i] for i in idx) / len(idx) if labelled else None}
    return out


def distributed():
    """(rank, world size); sets up the process group when run under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return (dist.get_rank() if world > 1 else 0), world


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", required=True)
    ap.add_argument("--arch", choices=["graspcaps", "baseline"], default="graspcaps")
    ap.add_argument("--preset", choices=list(net.PRESETS), default=None, help="default: paper on a GPU, cpu otherwise")
    ap.add_argument("--out", required=True, help="checkpoint directory")
    ap.add_argument("--epochs", type=int, nargs=2, default=None, metavar=("CLASSIFY", "GRASP"))
    ap.add_argument("--train-limit", type=int, default=None, help="use at most this many training samples")
    ap.add_argument("--batch", type=int, default=16, help="global batch (split over the processes under torchrun)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--grasp-loss", choices=["set", "paper"], default="set")
    ap.add_argument("--grasp-from", metavar="CKPT", help="skip the classification phase: start the grasping phase from this "
                    "checkpoint's trunk and reconstruction head (the trunk is frozen while grasping, so it is the trunk the "
                    "classification phase left) with fresh grasp heads; for loss ablations")
    ap.add_argument("--classify-from", metavar="CKPT", help="continue the classification phase from this checkpoint "
                    "(its whole network and its classification epochs; a fresh optimiser at --lr) up to the CLASSIFY "
                    "epochs of --epochs, then the grasping phase, its grasp heads as the start; with CLASSIFY its own "
                    "classification epochs, only the grasping phase runs (new labels for the same trunk)")
    ap.add_argument("--lr", type=float, default=None, help="learning rate (default: the preset's)")
    ap.add_argument("--geometry", action="store_true", help="GraspCaps that also takes the segment geometry (module doc)")
    args = ap.parse_args()

    rank, world = distributed()
    lead = rank == 0
    say = print if lead else (lambda *a, **k: None)
    if args.batch % world:
        raise SystemExit(f"--batch {args.batch} does not split over {world} processes")
    device = f"cuda:{rank % torch.cuda.device_count()}" if torch.cuda.is_available() else "cpu"
    preset = args.preset or ("paper" if device.startswith("cuda") else "cpu")
    e1, e2, lr = SCHEDULE[preset]
    if args.epochs:
        e1, e2 = args.epochs
    if args.lr is not None:
        lr = args.lr
    if args.threads:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed + rank)
    rng = np.random.default_rng(args.seed)  # the same on every process: the same batches

    os.makedirs(args.out, exist_ok=True)
    ckpt_path = os.path.join(args.out, f"{args.arch}.pt")
    # The checkpoint this run starts from, loaded once: its own (a resume), else --grasp-from's or
    # --classify-from's. A resume keeps its network's inputs; a new run adds the geometry with
    # --geometry or keeps its source's.
    resuming = os.path.exists(ckpt_path)
    source = ckpt_path if resuming else (args.grasp_from or args.classify_from)
    ck = torch.load(source, map_location=device, weights_only=False) if source else None
    source_geometry = bool(ck and ck["state"].get("geometry"))
    geometry = source_geometry if resuming else (args.geometry or source_geometry)

    data, meta = load(args.data)
    if geometry:
        data = with_geometry(data)
    radius = float(meta["assoc_radius_m"])
    split = {k: meta.get(k) for k in ("objects", "seed", "train_share")}
    if source and not resuming:
        # A run that starts from another run's network must train on the objects that run held
        # out as held out too: the same split seed and share (the objects may widen from the
        # built-in ones to the families, which are split apart and move no built-in object).
        theirs = ck["state"].get("split")
        if theirs and any(theirs.get(k) != split[k] for k in ("seed", "train_share")):
            raise SystemExit(f"{args.data}: its object split (seed {split['seed']}, train share {split['train_share']}) "
                             f"is not the one {source} trained on (seed {theirs.get('seed')}, train share "
                             f"{theirs.get('train_share')}), so objects it held out would be trained on")
    train = subset(data, data["split"] == 0)
    test = subset(data, data["split"] == 1)
    if args.train_limit and train["label"].shape[0] > args.train_limit:
        keep = torch.from_numpy(np.sort(rng.choice(train["label"].shape[0], args.train_limit, replace=False)))
        train = subset(train, keep)
    with_labels = labelled(meta)
    if not with_labels and e2 > 0:
        raise SystemExit(f"{args.data}: written with --no-labels (views only, no grasps); the grasping phase needs a "
                         "labelled file (train the classification epochs on it with --epochs C 0, then resume on a labelled one)")
    train = {k: v.to(device) for k, v in train.items()}
    test = {k: v.to(device) for k, v in test.items()}

    model = net.build(args.arch, preset, geometry)
    if geometry:
        model.geometry_mean.copy_(train["geometry"].mean(0).cpu())
        model.geometry_std.copy_(train["geometry"].std(0).cpu() + 1e-6)
    model = model.to(device)
    state = {"epoch": 0, "history": [], "geometry": geometry}
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    if resuming:
        model.load_state_dict(ck["model"])
        state = ck["state"]
        if state["epoch"] < e1 and ck["opt"] is not None:  # from_onnx.py writes none: a fresh Adam
            opt.load_state_dict(ck["opt"])
        if state.get("split", split) != split:
            raise SystemExit(f"{args.data}: its object split (objects, seed, train share) is not the one {ckpt_path} "
                             "trained on, so held-out objects would be trained on")
        say(f"resumed {ckpt_path} at epoch {state['epoch']}")
    elif args.grasp_from:
        fresh = {k: v for k, v in model.state_dict().items() if k.startswith(("heads.quat", "heads.quality", "heads.width"))}
        model.load_state_dict({**ck["model"], **fresh})
        state = {"epoch": e1, "history": [h for h in ck["state"]["history"] if h["phase"] == "classify"][:e1],
                 "grasp_from": args.grasp_from, "geometry": geometry}
        if ck["state"].get("frozen_batch_norm"):
            state["frozen_batch_norm"] = True
        say(f"grasping phase from {args.grasp_from}'s trunk, fresh grasp heads")
    elif args.classify_from:
        if geometry and not source_geometry:
            net.widen(model, ck["model"])
            say(f"geometry inputs added to {args.classify_from} (zero weights; statistics of the training views)")
        else:
            model.load_state_dict(ck["model"])
        history = [h for h in ck["state"]["history"] if h["phase"] == "classify"]
        if len(history) > e1:
            raise SystemExit(f"{args.classify_from} has {len(history)} classification epochs; --epochs asks for {e1}")
        state = {"epoch": len(history), "history": history, "classify_from": args.classify_from, "geometry": geometry}
        if ck["state"].get("frozen_batch_norm"):
            state["frozen_batch_norm"] = True  # from_onnx.py: unit statistics that must stay
        say(f"classification phase continued from {args.classify_from} at epoch {len(history)}, lr {lr}")

    def wrap():
        """The module the batches go through: DDP over the parameters that train now."""
        if world == 1:
            return model
        return torch.nn.parallel.DistributedDataParallel(model, find_unused_parameters=True)

    runner = wrap()
    n = train["label"].shape[0]
    say(f"{args.arch} ({preset}) on {device} x {world}: {n} train, {test['label'].shape[0]} test samples; epochs {e1} + {e2}; "
        f"lr {lr}; grasp loss {args.grasp_loss}")
    frozen = False
    for epoch in range(state["epoch"], e1 + e2):
        grasping = epoch >= e1
        if grasping and not frozen:
            frozen = True
            for m in model.trunk():
                for p in m.parameters():
                    p.requires_grad_(False)
            opt = torch.optim.Adam(model.heads.parameters(), lr=lr)
            state["grasp_opt"] = True
            if os.path.exists(ckpt_path) and epoch > e1:
                opt.load_state_dict(torch.load(ckpt_path, map_location=device, weights_only=False)["opt"])
            runner = wrap()
        model.train()
        for m in model.trunk() if grasping else []:
            m.eval()  # frozen: batch-norm statistics stay as trained
        if state.get("frozen_batch_norm"):
            # A checkpoint rebuilt from an export (from_onnx.py): its batch norms hold the folded
            # statistics, which batch statistics must not replace.
            for m in model.modules():
                if isinstance(m, (torch.nn.BatchNorm1d, torch.nn.BatchNorm2d)):
                    m.eval()
        perm = torch.from_numpy(rng.permutation(n)).to(device)
        t0, total, steps = time.time(), 0.0, 0
        for i in range(0, n - args.batch + 1, args.batch):
            idx = perm[i : i + args.batch][rank::world]
            pts = train["points"][idx]
            noise = torch.clamp(torch.randn_like(pts) * 0.0025, -0.005, 0.005)
            labels = train["label"][idx]
            scores, recon, quat, quality, width = forward(runner, train, idx, pts + noise, labels)
            loss = class_loss(args.arch, scores, labels) + BETA * F.mse_loss(recon, pts)
            if grasping and args.grasp_loss == "paper":
                loss = loss + grasp_loss(quat, quality, width, train["quaternion"][idx], train["quality"][idx], train["width"][idx])
            elif grasping:
                sets = point_sets(pts, train["scale"][idx], train["grasp_point"][idx], radius)
                loss = loss + set_loss(quat, quality, width, train["quality"][idx], sets, train["grasps"][idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item()
            steps += 1
        last = epoch + 1 == e1 + e2
        dt = time.time() - t0
        state["epoch"] = epoch + 1
        if lead:
            held_out = test if last else subset(test, torch.linspace(0, test["label"].shape[0] - 1, min(EVAL_EVERY_EPOCH, test["label"].shape[0])).long())
            metrics = evaluate(model, held_out, radius, labelled=with_labels)
            state["history"].append({"epoch": epoch + 1, "phase": "grasp" if grasping else "classify", "loss": total / max(steps, 1),
                                     "seconds": dt, "lr": lr, "test_accuracy": metrics["accuracy"], "test_grasp_accuracy": metrics["grasp_accuracy"],
                                     "data": os.path.basename(args.data)})
            state["split"] = split
            state["preset"], state["arch"], state["train_samples"] = preset, args.arch, n
            state["processes"], state["grasp_loss"] = world, args.grasp_loss
            state["final"] = metrics
            torch.save({"model": model.state_dict(), "opt": opt.state_dict(), "state": state}, ckpt_path)
            say(f"epoch {epoch + 1}/{e1 + e2} {'grasp' if grasping else 'classify'}: loss {total / max(steps, 1):.4f}, "
                f"test accuracy {metrics['accuracy']:.3f}"
                + "".join(f" ({k} {v['accuracy']:.3f})" for k, v in metrics.get("scenarios", {}).items())
                + (f", label agreement {metrics['grasp_accuracy']:.3f}" if with_labels else " (views only, no labels)")
                + f", {dt:.0f} s ({dt / max(steps, 1):.2f} s/step)",
                flush=True)
    if lead:
        with open(os.path.join(args.out, f"{args.arch}-metrics.json"), "w") as f:
            json.dump(state, f, indent=1)
    if world > 1:
        dist.barrier()
        dist.destroy_process_group()


if __name__ == "__main__":
    main()
