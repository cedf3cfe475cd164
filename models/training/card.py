"""Writes models/README.md (the model card) from recorded logs, so every figure in it comes from
a run: the dataset's figures (dataset_stats.py, the dataset command's output), the training
metrics train.py recorded, `graspcaps evaluate --json` and `graspcaps simulate --json`.

    python card.py logs/graspcaps-metrics.json logs/baseline-metrics.json \
        --cost logs/cost-paper.json logs/cost-cpu.json --models ../graspcaps.onnx ../baseline.onnx \
        --dataset logs/dataset-stats.json logs/dataset.log --evaluate logs/evaluate.json \
        [--ablation logs/graspcaps-paper-loss-metrics.json logs/evaluate-paper-loss.json] \
        --clutter logs/evaluate-piles.json --simulate logs/simulate-*.json \
        [--inference logs/bench-inference.json] > ../README.md

The cost files come from cost.py; the models' metadata gives the check of their inference form;
the inference speed comes from `benches/inference.rs` (GRASPCAPS_BENCH_JSON).
"""

import argparse
import glob
import json
import re
import shlex
import sys

import presets


def this_command():
    """The arguments card.py was run with, as a shell line: the card's own regenerating command
    (the simulate outputs folded back into their glob when they are all of logs/simulate-*.json)."""
    argv, out, simulate = sys.argv[1:], [], []
    for a in argv:
        if re.fullmatch(r"(.*/)?logs/simulate-[^/]*\.json", a):
            simulate.append(a)
            continue
        out.append(a)
    folded = sorted(glob.glob("logs/simulate-*.json"))
    if simulate:
        at = out.index("--simulate") + 1
        out[at:at] = ["logs/simulate-*.json"] if sorted(simulate) == folded else simulate
    return " ".join(a if a == "logs/simulate-*.json" else shlex.quote(a) for a in out)


def table(conf):
    head = "| true \\ predicted | " + " | ".join(c[:6] for c in presets.CLASSES) + " |"
    sep = "|---" * (len(presets.CLASSES) + 1) + "|"
    rows = [f"| {presets.CLASSES[i]} | " + " | ".join(str(v) for v in row) + " |" for i, row in enumerate(conf)]
    return "\n".join([head, sep] + rows)


def mcnemar(b, c):
    """Exact two-sided McNemar p-value for the discordant counts b and c."""
    from math import comb

    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    return min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2 ** n)


def model_meta(path):
    import onnx

    m = onnx.load(path, load_external_data=False)
    return {p.key: p.value for p in m.metadata_props}


def epochs(run, phase):
    """How many of a run's recorded epochs were of `phase` (classify or grasp)."""
    return sum(1 for h in run["history"] if h["phase"] == phase)


# The first dataset (train.py's early records do not name their file).
FIRST_DATA = "data.safetensors"
# How the chain's other files were written (`graspcaps dataset` options; docs/dataset.md).
DATASETS = {
    "data-surface.safetensors": ("--seed 1 --camera xtion-rig --objects builtin", "logs/dataset-surface-posed.log"),
    "views-posed.safetensors": ("--no-labels --seed 1 --per-class 1500 --pile-share 0.8 --camera xtion-rig --objects builtin",
                                "logs/dataset-views-posed.log"),
    "views-pieces.safetensors": ("--no-labels --seed 1 --per-class 1500 --pile-share 0.8 --pile-pieces 0.5 --camera xtion-rig "
                                 "--objects builtin", "logs/dataset-views-pieces.log"),
    "data-physics.safetensors": ("--seed 1 --camera xtion-rig --objects builtin", "logs/dataset-physics.log"),
    # Every view from its own sensor and rig pose, the built-in objects and the training families.
    "data-rigs.safetensors": ("--seed 1", "logs/dataset-rigs.log"),
    # As data-rigs, labelled by the execution test with the turn in the squeeze (format 4).
    "data-settled.safetensors": ("--seed 1", "logs/dataset-settled.log"),
    # Classification views from the rig distribution (seed 1: the other files' object split),
    # 70% in piles, half of those a piece of the object.
    "views-rigs.safetensors": ("--no-labels --seed 1 --per-class 800 --pile-share 0.7 --pile-pieces 0.5",
                               "logs/dataset-views-rigs.log"),
}
# Files labelled by the execution test with mass and grip (dataset format 3).
WEIGHED = {"data-physics.safetensors", "data-rigs.safetensors"}
# Files labelled by the execution test with the turn in the squeeze (dataset format 4).
SETTLED = {"data-settled.safetensors"}


def added(chain):
    """For each run of a chain (the first run, then each `--classify-from` continuation of the one
    before), the epochs it added: a continuation keeps the classification epochs of the run it
    continued in its history, so its own are those after them."""
    out, before = [], 0
    for r in chain:
        out.append([h for h in r["history"] if h["epoch"] > before])
        before = epochs(r, "classify")
    return out


def stretches(history, lr0):
    """Consecutive epochs of one phase, file and rate: (first, last, phase, file, lr); early records
    name no rate, which was the preset's `lr0`."""
    out = []
    for h in history:
        key = (h["phase"], h.get("data") or FIRST_DATA, h.get("lr") or lr0)
        if out and out[-1][2:] == key and out[-1][1] + 1 == h["epoch"]:
            out[-1] = (out[-1][0], h["epoch"], *key)
        else:
            out.append((h["epoch"], h["epoch"], *key))
    return out


def files(chain, lr0):
    """The dataset files a chain's runs trained on."""
    return {d for new in added(chain) for *_, d, _ in stretches(new, lr0)}


def newly(chain, k, flag):
    """Whether run k of a chain is the first to carry `flag` in its state (metrics files are
    train.py's state): `frozen_batch_norm` (rebuilt by from_onnx.py) or `geometry`."""
    return bool(chain[k].get(flag)) and not (k and chain[k - 1].get(flag))


def p_text(p):
    """A p-value as the card prints it: three decimals, or below 0.001 as a bound."""
    return "p < 0.001" if p < 0.001 else f"p = {p:.3f}"


def run_dir(k):
    """The checkpoint directory of run k of a chain in the reproduce commands."""
    return "ckpt" if k == 0 else ("ckpt-continued" if k == 1 else f"ckpt-{k + 1}")


def describe(chain, lr0):
    """One Markdown list item per run of a chain: what it started from and the epochs it added."""
    lines = []
    for k, new in enumerate(added(chain)):
        how = []
        if k:
            how.append("continuing run %d's network (`train.py --classify-from`, a fresh Adam)" % k)
        if newly(chain, k, "frozen_batch_norm"):
            how.append("rebuilt from its export (`from_onnx.py`: the batch norms, folded by the export, stay frozen)")
        if newly(chain, k, "geometry"):
            how.append("with the segment geometry as a second input (`--geometry`; zero weights at the start, so the same function)")
        parts = [f"epochs {a}-{b} {'classification' if ph == 'classify' else 'grasping'} on `{d}` at lr {lr}"
                 for a, b, ph, d, lr in stretches(new, lr0)]
        lines.append(f"{k + 1}. " + (", ".join(how) + ": " if how else "") + "; ".join(parts) + ".")
    return lines


def chain_commands(chain, arch, lr0):
    """The train.py (and export.py / from_onnx.py) commands of a chain; the last run's directory."""
    out, d = [], None
    for k, (r, new) in enumerate(zip(chain, added(chain))):
        here = run_dir(k)
        src = d
        if k and newly(chain, k, "frozen_batch_norm"):
            data = chain[k - 1]["history"][-1].get("data") or FIRST_DATA
            out.append(f"../../.venv/bin/python export.py --checkpoint {d}/{arch}.pt --data ../../{data} --out run{k}.onnx --fixture run{k}-parity.safetensors")
            out.append(f"../../.venv/bin/python from_onnx.py --onnx run{k}.onnx --metrics {d}/{arch}-metrics.json --fixture run{k}-parity.safetensors --out {d}-onnx")
            src = f"{d}-onnx"
        c, g = epochs(r, "classify"), epochs(r, "grasp")
        # One train.py command per file the run trained on in turn (a resume for each after the
        # first); the grasping epochs are the last command's.
        steps = []
        for *_, data, lr in stretches(new, lr0):
            if not steps or steps[-1][0] != data:
                steps.append((data, lr))
        for i, (data, lr) in enumerate(steps):
            gr = g if i == len(steps) - 1 else 0
            flags = ""
            if i == 0 and k:
                flags = f" --classify-from {src}/{arch}.pt" + (" --geometry" if newly(chain, k, "geometry") else "")
            rate = f" --lr {lr}" if lr != lr0 else ""
            out.append(f"../../.venv/bin/python train.py --data ../../{data} --arch {arch} --out {here}{flags} --epochs {c} {gr}{rate}")
        d = here
    return out, d



def ablation_section(w, evaluation, simulations, clutter):
    """GraspCaps against its ablation (the paper's claim) on every figure above that has both, and what
    the card can say of why, computed from the same logs."""
    def rate(k, n):
        return f"{100 * k / max(n, 1):.1f}% ({k}/{n})"
    rows = []
    by = {m["model"].split("/")[-1]: m["success"] for m in evaluation["models"]}
    if "graspcaps.onnx" in by and "baseline.onnx" in by:
        g, b = by["graspcaps.onnx"], by["baseline.onnx"]
        rows.append(("held-out views (`evaluate`)", g["successes"], g["attempts"], b["successes"], b["attempts"]))
    if clutter:
        cp = {p_["planner"].split("/")[-1]: p_["grasp_success"] for p_ in clutter["planners"]}
        if "graspcaps.onnx" in cp and "baseline.onnx" in cp:
            g, b = cp["graspcaps.onnx"], cp["baseline.onnx"]
            rows.append(("clearing piles, grasps (`evaluate --piles`)", g["successes"], g["attempts"], b["successes"], b["attempts"]))
    for scenario in ("isolated", "pile"):
        tot = {}
        for s_ in simulations:
            if s_["scenario"] != scenario:
                continue
            name = s_["planner"].split(" (")[0]
            k, n = tot.get(name, (0, 0))
            tot[name] = (k + s_["success"]["successes"], n + s_["success"]["attempts"])
        if "graspcaps model" in tot and "baseline model" in tot:
            (gk, gn), (bk, bn) = tot["graspcaps model"], tot["baseline model"]
            rows.append((f"simulated trials, {scenario} (`simulate`)", gk, gn, bk, bn))
    if not rows:
        return
    w("### GraspCaps against its ablation\n")
    w("The paper's claim is that the capsule layer makes grasps that hold more often than the same network without")
    w("it. Here, from the figures above:\n")
    w("| figure | graspcaps.onnx | baseline.onnx |")
    w("|---|---|---|")
    for name, gk, gn, bk, bn in rows:
        w(f"| {name} | {rate(gk, gn)} | {rate(bk, bn)} |")
    w("")
    c = evaluation.get("comparison") or {}
    wins = sum(1 for _, gk, gn, bk, bn in rows if gk / max(gn, 1) >= bk / max(bn, 1))
    paired = (f" On the paired held-out views GraspCaps alone held {c['only_a']} and the baseline alone {c['only_b']}"
              f" (exact McNemar {p_text(c['p_value'])}).") if c.get("a", "").endswith("graspcaps.onnx") else ""
    paired += simulate_pairs(simulations)
    if wins == len(rows):
        w(f"GraspCaps is at least the baseline's on every one.{paired}\n")
    else:
        w(f"GraspCaps is at least the baseline's on {wins} of {len(rows)}: the claim is not reproduced here.{paired}")
        planner = evaluation.get("planner")
        why = ("Why, untested: both networks are the `cpu` preset trained a few dozen epochs on two cores, not the"
               " paper's; and every planner here ends its choice with the same judge on the observed cloud")
        if planner:
            # Where the planner stands against the networks, from the same views: within the
            # networks' range (give or take 5 points), or above or below it.
            shares = [m["success"]["successes"] / max(m["success"]["attempts"], 1) for m in evaluation.get("models", [])]
            share = planner["successes"] / max(planner["attempts"], 1)
            if shares and share > max(shares) + 0.05:
                level = ("above the networks' (its candidates are also pitched out of the level the networks'"
                         " labels came from, `docs/simulation.md`)")
            elif shares and share < min(shares) - 0.05:
                level = "below the networks'"
            else:
                level = "about the networks' level"
            why += (f", with which the annealing planner, which has no network, holds {rate(planner['successes'], planner['attempts'])}"
                    f" of the held-out views, {level}, while some candidate holds in "
                    f"{rate(evaluation['oracle']['successes'], evaluation['oracle']['attempts'])} (the oracle)")
        w(why + ".\n")

def paired_outcomes(xs, ys):
    """Two runs' `simulate --json` attempts of one seed paired by index, where both met the same
    object: (pairs, held in both, held only in xs, held only in ys, left out for another
    object)."""
    n = both = only_x = only_y = other = 0
    for x, y in zip(xs, ys):
        if x["object_id"] != y["object_id"]:
            other += 1
            continue
        n += 1
        hx, hy = x["outcome"] == "success", y["outcome"] == "success"
        both, only_x, only_y = both + (hx and hy), only_x + (hx and not hy), only_y + (hy and not hx)
    return n, both, only_x, only_y, other


def simulate_pairs(simulations):
    """The isolated simulated attempts of GraspCaps and the baseline paired by seed and attempt
    (each attempt's scene and frame come from them alone; a pair whose objects differ, from a log
    of another binary, is left out), as a sentence with the exact McNemar test; empty without
    both."""
    runs = {}
    for s_ in simulations:
        if s_["scenario"] == "isolated":
            runs[(s_["planner"].split(" (")[0], s_["seed"])] = s_["attempts"]
    b = c = n = 0
    for (name, seed), attempts in runs.items():
        other = runs.get(("baseline model", seed))
        if name != "graspcaps model" or other is None:
            continue
        k, _, only_g, only_b, _ = paired_outcomes(attempts, other)
        n, b, c = n + k, b + only_g, c + only_b
    if not n:
        return ""
    return (f" On the {n} paired isolated simulated attempts GraspCaps alone held {b} and the baseline alone {c}"
            f" (exact McNemar {p_text(mcnemar(b, c))}).")


def main(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("metrics", nargs="+")
    ap.add_argument("--cost", nargs="*", default=[])
    ap.add_argument("--inference", help="the JSON `benches/inference.rs` writes (GRASPCAPS_BENCH_JSON): tract against "
                    "onnxruntime and against its floor")
    ap.add_argument("--models", nargs="*", default=[])
    ap.add_argument("--dataset", nargs=2, metavar=("STATS", "LOG"), help="dataset_stats.py's JSON, the dataset command's output")
    ap.add_argument("--evaluate", help="`graspcaps evaluate --json` of the shipped models")
    ap.add_argument("--ablation", nargs=2, metavar=("METRICS", "EVALUATE"), help="a GraspCaps trained with --grasp-loss paper, and its evaluation")
    ap.add_argument("--simulate", nargs="*", default=[], help="`graspcaps simulate --json` outputs")
    ap.add_argument("--clutter", help="`graspcaps evaluate --piles N --json` of the shipped models")
    ap.add_argument("--first", nargs="*", default=[], help="the metrics of the earlier runs of a model trained in a chain of `train.py --classify-from` runs, first run first "
                    "continued (its grasping epochs count in the training time)")
    ap.add_argument("--pile-segmentation", help="the dataset's `graspcaps dataset --pile-segmentation` when it is not the "
                    "default (its pile views cut another way than replay now cuts a pile)")
    ap.add_argument("--views-on", nargs="*", default=[], help="`graspcaps evaluate --json` of the shipped (and earlier) "
                    "models with other --camera and --objects (e.g. the held-out object families)")
    ap.add_argument("--real", help="`graspcaps evaluate --real DIR --json` of the shipped (and earlier) models")
    ap.add_argument("--dataset-flags", help="the `graspcaps dataset` flags of --dataset's file (default: `--seed 1` and "
                    "--pile-segmentation's)")
    ap.add_argument("--dataset-file", default=FIRST_DATA, help="the file --dataset describes")
    ap.add_argument("--before-commit", help="the commit whose models are the `*-before` ones of --views-on and --real")
    ap.add_argument("--heldout", nargs="*", default=[], help="heldout.py's figures of the shipped checkpoints on "
                    "another dataset's held-out views (e.g. one cut as replay now cuts a pile)")
    args = ap.parse_args(argv)
    cut = f" --pile-segmentation {args.pile_segmentation}" if args.pile_segmentation else ""
    runs = [json.load(open(p)) for p in args.metrics]
    earlier, first_runs = {}, []
    for p_ in args.first:
        r = json.load(open(p_))
        earlier.setdefault(r["arch"], []).append(r)
        first_runs.append((p_, r))
    chains = {r["arch"]: earlier.get(r["arch"], []) + [r] for r in runs}
    costs = [json.load(open(p)) for p in args.cost]
    metas = [(p.split("/")[-1], model_meta(p)) for p in args.models]
    stats = json.load(open(args.dataset[0])) if args.dataset else None
    dataset_seconds = None
    if args.dataset:
        m = re.search(r"; ([0-9.]+) s on (\d+) threads", open(args.dataset[1]).read())
        dataset_seconds = (float(m.group(1)), int(m.group(2))) if m else None
    evaluation = json.load(open(args.evaluate)) if args.evaluate else None
    ablation = (json.load(open(args.ablation[0])), json.load(open(args.ablation[1]))) if args.ablation else None
    simulations = [json.load(open(p)) for p in args.simulate]
    speed = json.load(open(args.inference)) if args.inference else None
    out = []
    w = out.append
    w("# The shipped models\n")
    w("`graspcaps.onnx` is GraspCaps (paper section 3); `baseline.onnx` is the paper's ablation, the same")
    w("network without the capsule layer. Both take `points [batch, 1024, 3]` (float32, normalised, in the")
    w("canonical Morton order; `docs/model.md`) and return `scores [batch, 8]`, `quaternion [batch, 1024, 4]`")
    w("(x, y, z, w), `quality [batch, 1024]` in [0, 1], `width [batch, 1024]` in metres and")
    w("`reconstruction [batch, 1024, 3]`. The contract (class order, normalisation, point order,")
    w("quaternion order, gripper frame, width unit), the preset, the dataset's SHA-256 and the held-out")
    w("metrics are in each file's ONNX `metadata_props` (`graspcaps.*`).\n")
    for name, meta in metas:
        if "graspcaps.geometry" in meta:
            w(f"`{name}` also takes `geometry [batch, 6]` ({', '.join(json.loads(meta['graspcaps.geometry']))}): the segment's")
            w("heights above the table, spreads along it and scale in metres, which the input normalisation hides")
            w("(`docs/model.md`); its metadata names them.\n")
    w("This card is written by `models/training/card.py` from the metrics `train.py` recorded.\n")
    w("## Data\n")
    r0 = runs[0]
    if stats:
        held = 100 * stats["held"] / max(stats["executed"], 1)
        per = sorted({c["views"] for c in stats["classes"]})
        per = f"{per[0]} per class" if len(per) == 1 else f"{per[0]} to {per[-1]} per class"
        flags = args.dataset_flags or f"--seed 1{cut}"
        w(f"`graspcaps dataset {flags}` (`docs/dataset.md`): {stats['views']:,} views, {per}, each labelled by")
        w(f"the execution test: {stats['executed']:,} candidate grasps placed as the replay places them and executed on the")
        w(f"true scene, {stats['held']:,} of them held ({held:.1f}%).")
        if stats.get("pile_views"):
            w(f"{stats['pile_views']:,} of the views are inside simulated piles of five: the object's segment as the replay's")
            w("perception cuts it out (partly hidden, with its neighbours' stray points), labelled by executions in the pile"
              + (f"; cut with `--pile-segmentation {args.pile_segmentation}`, which is not how replay cuts a pile now"
                 " (`docs/perception.md`)." if args.pile_segmentation and not args.dataset_flags else "."))
        if "xtion-rig" not in flags:
            w("Each view is seen by its own camera: a sensor drawn from the named ones (RealSense D435 and D415, Azure")
            w("Kinect, PrimeSense) at a pose from the rig distribution, with that sensor's artefacts (`--camera any`;")
            w("`docs/simulation.md`), of the 90 built-in objects and the nine training families (`--objects extended`).")
        if dataset_seconds:
            w(f"It took {dataset_seconds[0] / 60:.1f} min on {dataset_seconds[1]} threads here.")
        w(f"Split by object, 70/30: {stats['train_views']} training views of {stats['train_objects']} objects,")
        w(f"{stats['test_views']} held-out views of {stats['test_objects']} objects never seen in training.\n")
        w("| class | views | views where some grasp held | grasps held / executed | points with a quality target | mean quality target |")
        w("|---|---|---|---|---|---|")
        for c in stats["classes"]:
            w(f"| {c['class']} | {c['views']} | {c['views_with_a_hold']} | {c['held']:,} / {c['executed']:,} | "
              f"{100 * c['points_with_quality']:.0f}% | {c['mean_quality']:.3f} |")
        w("")
    others = sorted(set().union(*(files(chains[r["arch"]], presets.SCHEDULE["cpu"][2]) for r in runs)) - {FIRST_DATA})
    if others:
        w("Later runs of a chain (below) trained on other files of the same seed and object split (the same training and")
        w("held-out objects), as the dataset command reported them:\n")
        for f in others:
            opts, log = DATASETS[f]
            m = re.search(r"(\d+) samples \((\d+) train, (\d+) test; (\d+) in piles\); (\d+) grasps executed, (\d+) held "
                          r"\(([0-9.]+)%\).*?; ([0-9.]+) s on (\d+) threads", open(log).read())
            views, tr, te, piles, ex, held, pc, secs, th = m.groups()
            what = (f"{int(ex):,} grasps executed, {int(held):,} held ({pc}%)" if int(ex) else "no grasps executed (views for classification epochs only)")
            objects = ("" if "--objects builtin" in opts else
                       "; the training families' objects added to both sides of the split, the built-in objects split as before")
            w(f"- `{f}` (`graspcaps dataset {opts}`): {int(views):,} views ({tr} training, {te} held-out), {int(piles):,} of them in piles "
              f"cut as replay cuts a pile; {what}; {float(secs) / 60:.1f} min on {th} threads{objects}.")
        w("")
    w("## Preset and training\n")
    d1, d2, lr = presets.SCHEDULE["cpu"]
    # The schedule every model started with: a continued run's is that of the run it continued.
    base = chains[r0["arch"]][0]
    e1, e2 = epochs(base, "classify"), epochs(base, "grasp")
    p = presets.PRESETS["cpu"]
    w("Trained here on two CPU cores with the `cpu` preset; the `paper` preset (the paper's widths, k = 20,")
    w(f"300 + 200 epochs, lr 1e-5) is what `train.py` picks on a GPU. The `cpu` preset: k = {p['k']}, the k-NN graphs")
    w(f"built on every {p['feature_stride']}th point of the canonical order (256 points), EdgeConv widths {p['edge']},")
    w(f"embedding {p['emb']}, capsule FC {p['caps_fc']}, 16 primary capsules of 4, 8 class capsules of {p['digit']},")
    w(f"heads {p['head'][0]} -> {p['head'][1]}; {e1} classification epochs then {e2} grasping epochs"
      + (f" (`--epochs {e1} {e2}`; the preset's default is {d1} + {d2})" if (e1, e2) != (d1, d2) else "")
      + " with the feature and")
    w(f"capsule modules frozen; Adam, lr {lr}, batch 16, Gaussian point noise clipped to +-0.005.\n")
    for r in runs:
        if not r.get("classify_from"):
            continue
        w(f"{r['arch']} was trained in {len(chains[r['arch']])} runs, each continuing the one before with its grasp heads as the"
          " start (a grasping phase keeps the trunk frozen); the figures below are the last one's:\n")
        for line in describe(chains[r["arch"]], lr):
            w(line)
        w("")
    single = [r["arch"] for r in runs if not r.get("classify_from")]
    if single and len(runs) > 1:
        w(f"{' and '.join(single)} {'was' if len(single) == 1 else 'were'} trained in one run, so for fewer epochs.\n")
    w("Deviations from the paper, and why:\n")
    w("- widths, k, the strided k-NN and the epochs: what each preset costs, measured by `cost.py` on this")
    w("  machine (FLOPs counted by `torch.utils.flop_counter`, matrix products only; steps timed with the")
    w("  classification loss):\n")
    w("  | preset | parameters | forward GFLOP/sample | training step GFLOP/sample | batch-16 step | epoch of the training split |")
    w("  |---|---|---|---|---|---|")
    for c in costs:
        epoch_min = c["step_seconds"] * (r0["train_samples"] // c["batch"]) / 60
        w(f"  | {c['preset']} | {c['parameters'] / 1e6:.1f} M | {c['forward_gflop']:.2f} | {c['train_step_gflop']:.2f} | "
          f"{c['step_seconds']:.2f} s ({c['threads']} threads) | {epoch_min:.0f} min |")
    paper = next((c for c in costs if c["preset"] == "paper"), None)
    if paper:
        e1p, e2p, _ = presets.SCHEDULE["paper"]
        hours = paper["step_seconds"] * (r0["train_samples"] // paper["batch"]) * (e1p + e2p) / 3600
        w(f"\n  The paper's {e1p} + {e2p} epochs would take about {hours:.0f} hours here (grasping steps, with the")
        w("  trunk frozen, cost less than this estimate assumes), so the paper preset waits for a GPU.")
    w("- learning rate 1e-3 instead of 1e-5: with a dozen epochs the paper's rate would barely move the")
    w("  weights (a choice, not compared here).")
    w("- quality through a sigmoid and width as 0.08 m x sigmoid (the paper's heads are linear): keeps")
    w("  both in their physical range. The width loss is the squared error in millimetres (x alpha = 0.001).")
    w("- the baseline's classifier is trained with cross-entropy on its softmax (the margin loss is for capsules).")
    w("- labels: the paper's per-point targets are the nearest of 120 annealed grasps with their fitness as")
    w("  quality; here every label comes from the execution test (`docs/dataset.md`), since the annealing")
    w("  fitness does not predict whether a grasp holds (issue 12: the models trained on those labels held 1 of 30 simulated attempts).")
    w("- grasp loss: binary cross-entropy on the quality target, and per point the smallest rotation")
    w("  (1 - |<q, q_t>|, up to the half turn about the approach) plus width (0.003 per mm) error over the")
    w("  passing grasps within 1 cm (`train.py --grasp-loss set`), weighted by the quality target; the paper's")
    w("  loss (squared quality error, quality-weighted rotation and width error against one target per point) is")
    w("  `--grasp-loss paper`" + (", and its measured effect is below." if ablation else
      " (its effect was measured on an earlier model, trained on isolated views only, and not again for this one)."))
    w("- grasp selection: the network's grasp at every point (up to 1024) placed and judged on the observed scene;")
    w("  of those predicted to hold, the one the annealing planner would rank first (robust to small perturbations,")
    w("  then fit; the 4 best also annealed on the observed scene), not the best point that does not collide")
    w("  (`docs/model.md`); both are measured below.\n")
    if metas:
        w("## Inference form\n")
        w("`export.py` writes the DGCNN in an equivalent, cheaper form: the edge convolution")
        w("W [x_j - x_i, x_i] = A x_j + (B - A) x_i runs once per point instead of once per edge, batch norms are")
        w("folded into the products, and the max over the k neighbours is taken before the LeakyReLU (which is")
        w("increasing), leaving a gather and a max per edge; the k-NN ranking is one product [x_i, 1] . [2 x_j, -|x_j|^2].")
        w("Before writing, it checks the rewrite against the network as trained, both in float64:\n")
        for name, meta in metas:
            w(f"- `{name}`: largest difference over the held-out views {float(meta['graspcaps.factored_f64_max_abs_diff']):.1e}")
        inference = [c for c in costs if "inference_gflop" in c]
        if inference:
            w("")
            w("Forward pass FLOPs per sample, training form against inference form: " + "; ".join(
                f"{c['preset']} {c['forward_gflop']:.2f} against {c['inference_gflop']:.2f} GFLOP" for c in inference) + ".")
        w("")
    if speed:
        w("## Inference speed\n")
        fl = speed["floor"]
        w(f"`cargo bench --bench inference` (release build, {fl['threads']} threads, the parity fixture's views with every input")
        w("each model takes), with `GRASPCAPS_PYTHON` set to a Python with onnxruntime (`models/training/requirements.txt`,")
        w("`time_onnxruntime.py`: two intra-op threads, median of 20 passes); tract's figures are the bench's own timing")
        rounds = speed["batch_8"].get("rounds")
        if rounds:
            w(f"(median of 20 passes), in the same run: {rounds} rounds that each time both models with tract and then with")
            w("onnxruntime, each figure the median over the rounds. Goals: tract at most half of onnxruntime's time, and the")
            w("batch-8 pass at most twice its floor.\n")
        else:
            w("(mean of 10), in the same run. Goals: tract at most half of onnxruntime's time, and the batch-8 pass at most")
            w("twice its floor.\n")
        unfused = all("unfused_knn_ms" in speed[f"batch_{b}"] for b in ("1", "8"))
        w("| model | batch | tract (ms) | onnxruntime (ms) | tract / onnxruntime | stock tract ops, one thread (ms) |"
          + (" k-NN unfused (ms) |" if unfused else ""))
        w("|---|---|---|---|---|---|" + ("---|" if unfused else ""))
        for b in ("1", "8"):
            f = speed[f"batch_{b}"]
            for name in ("graspcaps", "baseline"):
                ort = f.get(f"{name}_onnxruntime_ms")
                ratio = f"{f[name + '_ms'] / ort:.2f}" if ort else "-"
                stock = f"{f['stock_ms']:.1f}" if name == "graspcaps" else "-"
                apart = (f" {f['unfused_knn_ms']:.2f} |" if name == "graspcaps" else " - |") if unfused else ""
                w(f"| {name} | {b} | {f[name + '_ms']:.2f} | {f'{ort:.2f}' if ort else '-'} | {ratio} | {stock} |{apart}")
        w("")
        if unfused:
            w("k-NN unfused: the shipped plan with each k-NN as a score matrix and a selection from it, as before `KnnTopk`")
            w("(`model::fast`: each row scored and selected in the cache, the same neighbours bit for bit); shipped / unfused: "
              + ", ".join(f"batch {b} {speed[f'batch_{b}']['graspcaps_ms'] / speed[f'batch_{b}']['unfused_knn_ms']:.2f}"
                          for b in ("1", "8")) + ".\n")
        w(f"The floor of a batch-{fl['batch']} GraspCaps pass: the {fl['fmas'] / 1e6:.1f} M multiply-adds tract's cost model counts in")
        w(f"its plan (`Model::fmas`, mostly the matrix products) at the {fl['matmul_fmas_per_s'] / 1e9:.1f} G multiply-adds/s tract reaches")
        w(f"on a 512 x 512 product on this machine, measured in the same {'rounds' if rounds else 'run'}: {fl['floor_ms']:.2f} ms, against the pass's")
        w(f"{fl['pass_ms']:.2f} ms, {fl['pass_ms'] / fl['floor_ms']:.1f}x the floor.")
        ratios = [speed[f"batch_{b}"]["graspcaps_ms"] / speed[f"batch_{b}"]["graspcaps_onnxruntime_ms"]
                  for b in ("1", "8") if speed[f"batch_{b}"].get("graspcaps_onnxruntime_ms")]
        met = lambda ok: "met" if ok else "not met"
        w(f"Against the goals: tract / onnxruntime at most 0.5, {met(bool(ratios) and max(ratios) <= 0.5)}; the pass at most twice its "
          f"floor, {met(fl['pass_ms'] <= 2 * fl['floor_ms'])}.\n")
    w("## Held-out results\n")
    last_data = [r["history"][-1].get("data") or FIRST_DATA for r in runs]
    if all(d in SETTLED for d in last_data):
        w("Both models' grasp heads last trained on labels of the execution test as it is now (dataset format 4:")
        w("the object weighed, the grip at most the gripper's rated force, the object turning in the squeeze;")
        w("`docs/simulation.md`), and the execution-test figures below are that test's.\n")
    elif all(d in WEIGHED for d in last_data):
        w("Both models' grasp heads last trained on labels of the execution test before an object could turn in the")
        w("squeeze (dataset format 3: the object weighed, the grip at most the gripper's rated force). The")
        w("execution-test figures below are those of the test as it is now, in which an object the patches cannot")
        w("hold turns in the squeeze and is weighed again (format 4, `docs/simulation.md`, step 5 of the execution")
        w("test); the models have not been retrained on its labels. What the change to the weighed test did to the")
        w("models trained on the geometric test's labels is in `docs/simulation.md#what-physics-changed`.\n")
    else:
        w("The execution-test figures below were measured with the test as it was when these models were trained:")
        w("geometric, with no mass or grip (dataset format 2). Since December 2026 the test weighs the object and")
        w("limits the grip (dataset format 3); the same `simulate` and `evaluate` commands under the new test, with")
        w("these models, are in `docs/simulation.md#what-physics-changed`. The models have not been retrained on the")
        w("new labels.\n")
    w("Label agreement (train.py's per-epoch figure, cheap): at the point the network rates best, some")
    w("passing grasp of the dataset labels the point, within 30 degrees (up to the half turn) and 1 cm of the")
    w("predicted rotation and width. What matters is the execution test, below.\n")
    w("| model | held-out views of | classification accuracy | label agreement | training time |")
    w("|---|---|---|---|---|")
    for r in runs:
        f = r["final"]
        secs = sum(h["seconds"] for new in added(chains[r["arch"]]) for h in new)
        data = r["history"][-1].get("data") or FIRST_DATA
        w(f"| {r['arch']} | `{data}` | {100 * f['accuracy']:.1f}% | {100 * f['grasp_accuracy']:.1f}% | {secs / 60:.0f} min |")
    w("")
    scen = [r for r in runs if r["final"].get("scenarios")]
    if scen:
        w("Classification by scenario, held-out views (a pile view is the segment perception cuts out of a")
        w("pile of five for its object: occluded, with its neighbours' stray points):\n")
        w("| model | held-out views of | " + " | ".join(f"{k} views" for k in scen[0]["final"]["scenarios"]) + " |")
        w("|---" * (len(scen[0]["final"]["scenarios"]) + 2) + "|")
        for r in scen:
            cells = [f"{100 * v['accuracy']:.1f}% of {v['samples']}" for v in r["final"]["scenarios"].values()]
            w(f"| {r['arch']} | `{r['history'][-1].get('data') or FIRST_DATA}` | " + " | ".join(cells) + " |")
        w("")
    heldout = [json.load(open(p_)) for p_ in args.heldout]
    if heldout:
        w("The shipped checkpoints on the held-out views of other files of the same seed and objects (`heldout.py`;")
        w("classification only for a `--no-labels` file):\n")
        w("| model | held-out views of | pile views cut by | all | isolated views | pile views |")
        w("|---|---|---|---|---|---|")
        for h in heldout:
            sc = h.get("scenarios", {})
            cell = lambda k: f"{100 * sc[k]['accuracy']:.1f}% of {sc[k]['samples']}" if k in sc else "-"
            w(f"| {h['arch']} (shipped) | `{h.get('data', 'data-surface.safetensors')}` | {h.get('pile_segmentation')} | "
              f"{100 * h['accuracy']:.1f}% | {cell('isolated')} | {cell('pile')} |")
        w("")
    pct = lambda r: "-" if r["rate"] is None else f"{100 * r['rate']:.1f}% [{100 * r['low']:.1f}, {100 * r['high']:.1f}]"
    if evaluation:
        e = evaluation
        w("### Execution success on held-out views (`graspcaps evaluate`)\n")
        w(f"{len(e['views'])} held-out views of the dataset (seed {e['seed']}); each model's grasp, chosen by the replay's")
        w("pipeline, executed on the true scene (95% Wilson intervals):\n")
        w("| grasps by | success (judged selection) | success (paper's selection) | class accuracy | mean quality: held / failed |")
        w("|---|---|---|---|---|")
        q = lambda v: "-" if v is None else f"{v:.3f}"
        for m in e["models"]:
            w(f"| {m['model'].split('/')[-1]} | {pct(m['success'])} | {pct(m['paper_success'])} | "
              f"{100 * m['class_accuracy']:.1f}% | {q(m['mean_quality_held'])} / {q(m['mean_quality_failed'])} |")
        w(f"| annealing planner (observed cloud) | {pct(e['planner'])} | | | |")
        w(f"| oracle (some candidate holds) | {pct(e['oracle'])} | | | |")
        w("")
        if len(e.get("scenarios", [])) > 1:
            w("By scenario (success of the judged selection; class accuracy):\n")
            w("| scenario | views | " + " | ".join(m["model"].split("/")[-1] for m in e["models"]) + " | annealing planner |")
            w("|---" * (len(e["models"]) + 3) + "|")
            for sc in e["scenarios"]:
                cells = [f"{pct(r)}; {100 * a:.1f}%" for r, a in zip(sc["success"], sc["class_accuracy"])]
                w(f"| {sc['scenario']} | {sc['views']} | " + " | ".join(cells) + f" | {pct(sc['planner'])} |")
            w("")
        c = e.get("comparison")
        if c:
            w(f"Paired on the same views (exact McNemar): both held {c['both']}, only {c['a'].split('/')[-1]} {c['only_a']},")
            w(f"only {c['b'].split('/')[-1]} {c['only_b']}, neither {c['neither']}; {p_text(c['p_value'])}.\n")
        w("| class | " + " | ".join(m["model"].split("/")[-1] for m in e["models"]) + " | annealing planner |")
        w("|---" * (len(e["models"]) + 2) + "|")
        for i, name in enumerate(presets.CLASSES):
            cells = [pct(m["per_class"][i]) for m in e["models"]] + [pct(e["planner_per_class"][i])]
            w(f"| {name} | " + " | ".join(cells) + " |")
        w("")
        if e.get("physics"):
            ph = e["physics"]
            below = [a["class"] for a in ph if a["class"] != "all" and a["agreement"]["rate"] < 0.9]
            w("The execution test (quasi-static) against the same grasps lifted and shaken in rapier (`evaluate --physics`,")
            w("`docs/simulation.md#lift-and-shake`), every chosen grasp of the models and the annealing planner that")
            w("reached the wrench stage:\n")
            w("| class | grasps | both held | only the execution test | only lift and shake | neither | agreement |")
            w("|---|---|---|---|---|---|---|")
            for a in ph:
                w(f"| {a['class']} | {a['grasps']} | {a['both_held']} | {a['only_quasi_static']} | {a['only_dynamic']} | "
                  f"{a['neither']} | {pct(a['agreement'])} |")
            w("")
            w("Against the goal of at least 90% per class: " + ("met." if not below else
              f"not met for {', '.join(below)}.") + "\n")
    views_on = [json.load(open(p_)) for p_ in args.views_on]
    if views_on or args.real:
        w("### Cameras, unseen objects and real frames\n")
        w("The same figures on views from other cameras and objects (`graspcaps evaluate --camera C --objects O`;")
        w("`any`: per view a sensor and rig pose drawn from `docs/simulation.md`'s distribution; `held-out`: the object")
        w("families no model trains on, every one unseen). A model named `*-before` is the one shipped before this")
        w("card's training run, evaluated on the same views. Class accuracy by scenario; success of the judged selection:\n")
        w("| camera | objects | views | model | class accuracy, isolated | class accuracy, piles | success |")
        w("|---|---|---|---|---|---|---|")
        for e in views_on:
            by = {sc["scenario"]: sc for sc in e.get("scenarios", [])}
            for k, m in enumerate(e["models"]):
                cell = lambda sc: "-" if sc not in by else f"{100 * by[sc]['class_accuracy'][k]:.1f}% of {by[sc]['views']}"
                w(f"| {e.get('camera', '?')} | {e.get('objects', '?')} | {len(e['views'])} | {m['model'].split('/')[-1]} | "
                  f"{cell('isolated')} | {cell('pile')} | {pct(m['success'])} |")
            c = e.get("comparison")
            if c:
                w(f"| | | | paired: only {c['a'].split('/')[-1]} held {c['only_a']}, only {c['b'].split('/')[-1]} "
                  f"{c['only_b']} ({p_text(c['p_value'])}) | | | |")
        w("")
        if args.real:
            r = json.load(open(args.real))
            w(f"Real frames (`graspcaps evaluate --real`, {r['frames']} frames of `{r['dir']}`; segments that are the whole")
            w(f"object: isolated {pct(r['isolated_whole'])}, clutter {pct(r['clutter_whole'])}):\n")
            w("| model | isolated objects named right | clutter objects named right | ... by their own segment | targets on objects |")
            w("|---|---|---|---|---|")
            frac = lambda x: "-" if not x["attempts"] else f"{x['successes']}/{x['attempts']}"
            for m in r["summary"]:
                w(f"| {m['model']} | {frac(m['isolated_named'])} | {frac(m['clutter_named'])} | {frac(m['clutter_named_own'])} | "
                  f"{frac(m['targets_on_objects'])} |")
            w("")
    if ablation:
        metrics, ev = ablation
        m = ev["models"][0]
        w("### The loss, measured\n")
        w("GraspCaps trained the same way but with the paper's grasp loss on the per-point targets")
        w("(`--grasp-loss paper`); its grasping phase starts from the shipped model's trunk (`--grasp-from`,")
        w("the trunk is frozen while grasping), so only the grasp heads' loss differs. On the same")
        w(f"{len(ev['views'])} views: classification")
        w(f"{100 * m['class_accuracy']:.1f}%, execution success {pct(m['success'])} (judged selection) and")
        w(f"{pct(m['paper_success'])} (paper's selection), label agreement {100 * metrics['final']['grasp_accuracy']:.1f}%.")
        if evaluation:
            shipped = {v["sample"]: v["models"][0]["held"] for v in evaluation["views"]}
            pairs = [(shipped[v["sample"]], v["models"][0]["held"]) for v in ev["views"] if v["sample"] in shipped]
            only_set = sum(1 for a, b in pairs if a and not b)
            only_paper = sum(1 for a, b in pairs if b and not a)
            w(f"Paired with the shipped GraspCaps (set loss) on the {len(pairs)} common views: only the set loss held")
            w(f"{only_set}, only the paper's loss {only_paper}; exact McNemar {p_text(mcnemar(only_set, only_paper))}.")
        w("")
    if args.clutter:
        c = json.load(open(args.clutter))
        w("### Clearing piles (`graspcaps evaluate --piles`)\n")
        w(f"{c['rounds']} simulated clutter-removal rounds per planner (as VGN's): piles of five of the {c['objects']} held-out")
        w("objects, attempts until the pile is cleared, no grasp is found or two attempts in a row fail; round k starts")
        w(f"from the same pile for every planner; perception's {c['segmentation']} segments, the planner plans on the three")
        w("largest and the grasp of highest quality is executed. Finished rounds, 95% Wilson intervals (percent cleared")
        w("counts objects, which a round ties together, so its interval is optimistic):\n")
        w("| planner | attempts | grasp success | percent cleared | rounds cleared |")
        w("|---|---|---|---|---|")
        for p_ in c["planners"]:
            done = [r for r in p_["rounds"] if r["ended"]]
            full = sum(1 for r in done if r["ended"] == "cleared")
            w(f"| {p_['planner'].split('/')[-1]} | {p_['grasp_success']['attempts']} | {pct(p_['grasp_success'])} | "
              f"{pct(p_['percent_cleared'])} | {full} of {len(done)} |")
        w("")
        first = c.get("first_attempts") or []
        if first:
            w("A round's later attempts see what the planner's own earlier grasps left, so only each round's first")
            w("attempt is made on the same pile, seen in the same frame, by every planner.")
            w("Paired on those:\n")
            w("| planner | held first | planner | held first | only the first | only the second | exact McNemar |")
            w("|---|---|---|---|---|---|---|")
            for f in first:
                n = f["both"] + f["only_a"] + f["only_b"] + f["neither"]
                w(f"| {f['a'].split('/')[-1]} | {f['both'] + f['only_a']} of {n} | {f['b'].split('/')[-1]} | "
                  f"{f['both'] + f['only_b']} of {n} | {f['only_a']} | {f['only_b']} | {p_text(f['p_value'])} |")
            w("")
    if simulations:
        w("### Simulated trials (`graspcaps simulate`)\n")
        w("Whole attempts: render, perceive, plan, execute on the true scene.\n")
        w("| scenario | planner | seeds | attempts | success |")
        w("|---|---|---|---|---|")
        groups = {}
        for s_ in simulations:
            groups.setdefault((s_["scenario"], s_["planner"].split(" (")[0]), []).append(s_)
        for (scenario, planner), runs_ in groups.items():
            k = sum(r["success"]["successes"] for r in runs_)
            n = sum(r["success"]["attempts"] for r in runs_)
            z = 1.959963984540054
            p_ = k / max(n, 1)
            centre = (p_ + z * z / (2 * n)) / (1 + z * z / n)
            half = z / (1 + z * z / n) * (p_ * (1 - p_) / n + z * z / (4 * n * n)) ** 0.5
            seeds = ", ".join(str(r["seed"]) for r in runs_)
            w(f"| {scenario} | {planner} | {seeds} | {n} | {100 * p_:.1f}% [{100 * max(centre - half, 0):.1f}, {100 * min(centre + half, 1):.1f}] |")
        w("")
    if evaluation and simulations:
        ablation_section(w, evaluation, simulations, json.load(open(args.clutter)) if args.clutter else None)
    for r in runs:
        w(f"### {r['arch']}: confusion matrix (held-out views)\n")
        w(table(r["final"]["confusion"]))
        w("")
        chain = chains[r["arch"]]
        w(("| run " if len(chain) > 1 else "") + "| epoch | phase | held-out views of | loss | test accuracy | label agreement |")
        w(("|---" if len(chain) > 1 else "") + "|---|---|---|---|---|---|")
        ratio = lambda v: "-" if v is None else f"{100 * v:.1f}%"
        for k, new in enumerate(added(chain)):
            for h in new:
                w((f"| {k + 1} " if len(chain) > 1 else "") + f"| {h['epoch']} | {h['phase']} | `{h.get('data') or FIRST_DATA}` | "
                  f"{h['loss']:.4f} | {ratio(h['test_accuracy'])} | {ratio(h['test_grasp_accuracy'])} |")
        w("")
    w("Per-epoch figures use 320 evenly spaced held-out views; the last row uses all of them.\n")
    w("## Reproduce\n")
    w("```sh")
    w("python3 -m venv .venv && .venv/bin/pip install -r models/training/requirements.txt")
    w(f"cargo run --release -- dataset --out data.safetensors --seed 1{cut} --camera xtion-rig --objects builtin 2> models/training/logs/dataset.log")
    w("cd models/training")
    stats_json = args.dataset[0].split("/")[-1] if args.dataset else "dataset-stats.json"
    w(f"../../.venv/bin/python dataset_stats.py ../../{args.dataset_file} --json logs/{stats_json}")
    ep = f" --epochs {e1} {e2}" if (e1, e2) != (d1, d2) else ""
    cont = {r["arch"]: r for r in runs if r.get("classify_from")}
    written = set().union(*(files(chains[r["arch"]], lr) for r in runs))
    written |= {h.get("data", "data-surface.safetensors") for h in heldout}
    for f in sorted(written - {FIRST_DATA}):
        opts, log = DATASETS[f]
        w(f"cargo run --release -- dataset {opts} --out ../../{f} 2> {log}")
    last = {}
    for arch in ("graspcaps", "baseline"):
        if arch in cont:
            cmds, last[arch] = chain_commands(chains[arch], arch, lr)
            for c in cmds:
                w(c)
        else:
            w(f"../../.venv/bin/python train.py --data ../../data.safetensors --arch {arch} --out ckpt{ep}")
            last[arch] = "ckpt"
    for r in runs:
        arch = r["arch"]
        data = r["history"][-1].get("data") or FIRST_DATA
        w(f"../../.venv/bin/python export.py --checkpoint {last[arch]}/{arch}.pt --data ../../{data} --out ../{arch}.onnx --fixture ../../tests/data/model/{arch}-parity.safetensors")
    for h, p_ in zip(heldout, args.heldout):
        w(f"../../.venv/bin/python heldout.py {last.get(h['arch'], 'ckpt')}/{h['arch']}.pt ../../{h.get('data', 'data-surface.safetensors')} > logs/{p_.split('/')[-1]}")
    w("../../.venv/bin/python cost.py --preset paper --json logs/cost-paper.json")
    w("../../.venv/bin/python cost.py --preset cpu --json logs/cost-cpu.json")
    physics = " --physics" if evaluation and evaluation.get("physics") else ""
    w(f"(cd ../.. && cargo run --release -- evaluate --views 256{physics} --camera xtion-rig --json) > logs/evaluate.json")
    w("(cd ../.. && cargo run --release -- evaluate --piles 40 --camera xtion-rig --json) > logs/evaluate-piles.json")
    w("(cd ../.. && cargo run --release -- evaluate --piles 40 --camera xtion-rig --segmentation voxel --json) > logs/evaluate-piles-voxel.json  # docs/perception.md")
    w("(cd ../.. && cargo run --release -- evaluate --piles 40 --camera xtion-rig --segmentation convex --json) > logs/evaluate-piles-convex.json  # docs/perception.md")
    if views_on or args.real:
        before = args.before_commit or "HEAD~1"
        w(f"git show {before}:models/graspcaps.onnx > ../../graspcaps-before.onnx")
        w(f"git show {before}:models/baseline.onnx > ../../baseline-before.onnx")
        four = "--model models/graspcaps.onnx --model models/baseline.onnx --model graspcaps-before.onnx --model baseline-before.onnx"
        for e, p_ in zip(views_on, args.views_on):
            w(f"(cd ../.. && cargo run --release -- evaluate --views {len(e['views'])} --camera {e.get('camera')} --objects "
              f"{e.get('objects')} {four} --json) > logs/{p_.split('/')[-1]}")
        if args.real:
            w(f"(cd ../.. && cargo run --release -- evaluate --real tests/data/real-frames {four} --json) > logs/{args.real.split('/')[-1]}")
    for arch in ("graspcaps", "baseline"):
        w(f"cp {last[arch]}/{arch}-metrics.json logs/")
    for p_, r in first_runs:
        w(f"cp {run_dir(chains[r['arch']].index(r))}/{r['arch']}-metrics.json logs/{p_.split('/')[-1]}")
    w("for seed in 1 2 3 4; do for m in annealing graspcaps baseline; do")
    w("  if [ $m = annealing ]; then model=; else model=\"--model models/$m.onnx\"; fi")
    w("  (cd ../.. && cargo run --release -- simulate --scenario isolated --attempts 30 --seed $seed $model --out /tmp/s.mcap --json) > logs/simulate-$m-$seed.json")
    w("done; done")
    if any(s_["scenario"] == "pile" for s_ in simulations):
        w("for m in graspcaps baseline; do for seed in 1 2 3; do")
        w("  (cd ../.. && cargo run --release -- simulate --scenario pile --attempts 40 --seed $seed --model models/$m.onnx --out /tmp/s.mcap --json) > logs/simulate-pile-$m-$seed.json")
        w("done; done")
        w("for seed in 11 12 13; do")
        w("  (cd ../.. && cargo run --release -- simulate --scenario pile --attempts 40 --seed $seed --out /tmp/s.mcap --json) > logs/simulate-pile-annealing-$seed.json")
        w("done")
    if ablation:
        w("../../.venv/bin/python train.py --data ../../data.safetensors --arch graspcaps --out ckpt-paper --grasp-loss paper --grasp-from ckpt/graspcaps.pt")
        w("cp ckpt-paper/graspcaps-metrics.json logs/graspcaps-paper-loss-metrics.json")
        w("../../.venv/bin/python export.py --checkpoint ckpt-paper/graspcaps.pt --data ../../data.safetensors --out paper-loss.onnx --fixture paper-loss-parity.safetensors")
        w("(cd ../.. && cargo run --release -- evaluate --model models/training/paper-loss.onnx --views 256 --json) > logs/evaluate-paper-loss.json")
    if speed:
        w("(cd ../.. && GRASPCAPS_PYTHON=$PWD/.venv/bin/python GRASPCAPS_BENCH_JSON=models/training/logs/bench-inference.json cargo bench --bench inference) 2> logs/bench-inference.txt")
    w(f"../../.venv/bin/python card.py {this_command()} > ../README.md")
    w("```")
    w("")
    w("`train.py` runs unchanged under `torchrun --nproc-per-node N` (DDP); `check_ddp.sh` compares two")
    w("processes with one on a small dataset. `graspcaps dataset --shard K/N` and `--merge` split the dataset")
    w("over array jobs (`docs/dataset.md`).")
    w("\nTraining resumes from the last checkpoint when interrupted. `from_onnx.py` rebuilds a training checkpoint from")
    w("an exported model (the batch norms, folded by the export, come back as unit statistics and stay frozen), so")
    w("the shipped network can be trained further without its checkpoint; `graspcaps dataset --no-labels` writes views")
    w("without labels for classification epochs (`train.py --epochs C 0`), resumed on a labelled file for the grasping")
    views_runs = [k + 1 for k, new in enumerate(added(chains["graspcaps"])) if any(
        h["phase"] == "classify" and (h.get("data") or FIRST_DATA).startswith("views-") for h in new)]
    if views_runs:
        w("epochs (`docs/dataset.md`); " + ("run" if len(views_runs) == 1 else "runs") + " "
          + ", ".join(map(str, views_runs[:-1])) + (" and " if len(views_runs) > 1 else "") + str(views_runs[-1])
          + " of the shipped GraspCaps trained so (`docs/perception.md`).")
    else:
        w("epochs (`docs/dataset.md`).")
    print("\n".join(out))


if __name__ == "__main__":
    main(sys.argv[1:])
