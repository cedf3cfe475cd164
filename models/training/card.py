"""Writes models/README.md (the model card) from the training metrics, so every figure in it
comes from the held-out evaluation train.py recorded.

    python card.py logs/graspcaps-metrics.json logs/baseline-metrics.json \
        --cost logs/cost-paper.json logs/cost-cpu.json --models ../graspcaps.onnx ../baseline.onnx \
        --breakdown logs/graspcaps-breakdown.json logs/baseline-breakdown.json \
        --evaluate logs/graspcaps-evaluate.json logs/baseline-evaluate.json > ../README.md

The cost files come from cost.py; the models' metadata gives the check of their inference form.
"""

import argparse

import json
import sys

import net
import train


def table(conf):
    head = "| true \\ predicted | " + " | ".join(c[:6] for c in net.CLASSES) + " |"
    sep = "|---" * (len(net.CLASSES) + 1) + "|"
    rows = [f"| {net.CLASSES[i]} | " + " | ".join(str(v) for v in row) + " |" for i, row in enumerate(conf)]
    return "\n".join([head, sep] + rows)


def model_meta(path):
    import onnx

    m = onnx.load(path, load_external_data=False)
    return {p.key: p.value for p in m.metadata_props}


def main(argv):
    ap = argparse.ArgumentParser()
    ap.add_argument("metrics", nargs="+")
    ap.add_argument("--cost", nargs="*", default=[])
    ap.add_argument("--models", nargs="*", default=[])
    ap.add_argument("--breakdown", nargs="*", default=[], help="breakdown.py's JSON per model")
    ap.add_argument("--evaluate", nargs="*", default=[], help="`graspcaps evaluate --json` per model")
    args = ap.parse_args(argv)
    runs = [json.load(open(p)) for p in args.metrics]
    costs = [json.load(open(p)) for p in args.cost]
    metas = [(p.split("/")[-1], model_meta(p)) for p in args.models]
    breakdowns = [json.load(open(p)) for p in args.breakdown]
    evaluations = [json.load(open(p)) for p in args.evaluate]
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
    w("This card is written by `models/training/card.py` from the metrics `train.py` recorded.\n")
    w("## Data\n")
    r0 = runs[0]
    w(f"`graspcaps dataset --seed 1` (the paper's size: 4,576 views, 572 per class, 120 annealed grasps per view;")
    w(f"`docs/dataset.md`). Split by object, 70/30: {r0['train_samples']} training views of 62 objects,")
    w(f"{r0['final']['samples']} held-out views of 28 objects never seen in training.\n")
    w("## Preset and training\n")
    e1, e2, lr = train.SCHEDULE["cpu"]
    p = net.PRESETS["cpu"]
    w("Trained here on two CPU cores with the `cpu` preset; the `paper` preset (the paper's widths, k = 20,")
    w(f"300 + 200 epochs, lr 1e-5) is what `train.py` picks on a GPU. The `cpu` preset: k = {p['k']}, the k-NN graphs")
    w(f"built on every {p['feature_stride']}th point of the canonical order (256 points), EdgeConv widths {p['edge']},")
    w(f"embedding {p['emb']}, capsule FC {p['caps_fc']}, 16 primary capsules of 4, 8 class capsules of {p['digit']},")
    w(f"heads {p['head'][0]} -> {p['head'][1]}; {e1} classification epochs then {e2} grasping epochs with the feature and")
    w(f"capsule modules frozen; Adam, lr {lr}, batch 16, Gaussian point noise clipped to +-0.005.\n")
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
        e1p, e2p, _ = train.SCHEDULE["paper"]
        hours = paper["step_seconds"] * (r0["train_samples"] // paper["batch"]) * (e1p + e2p) / 3600
        w(f"\n  The paper's {e1p} + {e2p} epochs would take about {hours:.0f} hours here (grasping steps, with the")
        w("  trunk frozen, cost less than this estimate assumes), so the paper preset waits for a GPU.")
    w("- learning rate 1e-3 instead of 1e-5: with a dozen epochs the paper's rate would barely move the")
    w("  weights (a choice, not compared here).")
    w("- quality through a sigmoid and width as 0.08 m x sigmoid (the paper's heads are linear): keeps")
    w("  both in their physical range. The width loss is the squared error in millimetres (x alpha = 0.001).")
    w("- the baseline's classifier is trained with cross-entropy on its softmax (the margin loss is for capsules).\n")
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
    w("## Held-out results\n")
    w("Grasp accuracy (defined here): at the point the network rates best, the dataset's target quality is")
    w("at least 0.3, the predicted rotation is within 30 degrees of the target (up to the 180-degree turn")
    w("about the approach axis) and the width within 1 cm.\n")
    w("| model | classification accuracy | grasp accuracy | training time |")
    w("|---|---|---|---|")
    for r in runs:
        f = r["final"]
        secs = sum(h["seconds"] for h in r["history"])
        w(f"| {r['arch']} | {100 * f['accuracy']:.1f}% | {100 * f['grasp_accuracy']:.1f}% | {secs / 60:.0f} min |")
    w("")
    if breakdowns:
        pct = lambda v: f"{100 * v:.1f}%"
        w("Reading the grasp accuracy (`breakdown.py`, all held-out views): each of its three tests on its own")
        w("at the point the network rates best; the same rotation and width tests at the point the dataset")
        w("rates best (an oracle for the choice of point); and how often a uniformly random rotation passes")
        w("the 30-degree test.\n")
        w("| model | target quality >= 0.3 | rotation within 30 deg | width within 1 cm | median rotation error | median width error | at the oracle point: rotation / width | random rotation |")
        w("|---|---|---|---|---|---|---|---|")
        for b in breakdowns:
            w(f"| {b['arch']} | {pct(b['chosen_quality_ok'])} | {pct(b['chosen_rotation_ok'])} | {pct(b['chosen_width_ok'])} | "
              f"{b['chosen_median_angle_deg']:.0f} deg | {b['chosen_median_width_error_mm']:.1f} mm | "
              f"{pct(b['oracle_rotation_ok'])} / {pct(b['oracle_width_ok'])} | {pct(b['chance_rotation_ok'])} |")
        w("")
    if evaluations:
        w("### Simulated grasp success\n")
        w("`graspcaps evaluate` (docs/model.md) runs the replay's whole pipeline (8 permutations, vote,")
        w("smoothing, collision fallback) on held-out views rendered again from the dataset's seed, and scores")
        w("the chosen grasp on the true scene with the dataset's grasp quality (the annealer's fitness over its")
        w("maximum; 0 when the gripper collides). Success: quality at least 0.3. The references use the same")
        w("views: the annealer's starting guess, and an annealed grasp, each at a random object point.\n")
        w("| model | views | class accuracy | model: success / mean quality | annealer's start: success / mean | annealed: success / mean |")
        w("|---|---|---|---|---|---|")
        for e in evaluations:
            arch = e["model"].split("/")[-1]
            r = lambda k: f"{100 * e[k]['success']:.1f}% / {e[k]['mean_quality']:.3f}"
            w(f"| {arch} | {len(e['views'])} | {100 * e['class_accuracy']:.1f}% | {r('model_rate')} | {r('guess_rate')} | {r('annealed_rate')} |")
        w("")
    for r in runs:
        w(f"### {r['arch']}: confusion matrix (held-out views)\n")
        w(table(r["final"]["confusion"]))
        w("")
        w("| epoch | phase | loss | test accuracy | test grasp accuracy |")
        w("|---|---|---|---|---|")
        for h in r["history"]:
            w(f"| {h['epoch']} | {h['phase']} | {h['loss']:.4f} | {100 * h['test_accuracy']:.1f}% | {100 * h['test_grasp_accuracy']:.1f}% |")
        w("")
    w("Per-epoch figures use 320 evenly spaced held-out views; the last row uses all of them.\n")
    w("## Reproduce\n")
    w("```sh")
    w("python3 -m venv .venv && .venv/bin/pip install -r models/training/requirements.txt")
    w("cargo run --release -- dataset --out data.safetensors --seed 1")
    w("cd models/training")
    w("../../.venv/bin/python train.py --data ../../data.safetensors --arch graspcaps --out ckpt")
    w("../../.venv/bin/python train.py --data ../../data.safetensors --arch baseline --out ckpt")
    w("../../.venv/bin/python export.py --checkpoint ckpt/graspcaps.pt --data ../../data.safetensors --out ../graspcaps.onnx --fixture ../../tests/data/model/graspcaps-parity.safetensors")
    w("../../.venv/bin/python export.py --checkpoint ckpt/baseline.pt --data ../../data.safetensors --out ../baseline.onnx --fixture ../../tests/data/model/baseline-parity.safetensors")
    w("../../.venv/bin/python cost.py --preset paper --json ckpt/cost-paper.json")
    w("../../.venv/bin/python cost.py --preset cpu --json ckpt/cost-cpu.json")
    w("../../.venv/bin/python breakdown.py --checkpoint ckpt/graspcaps.pt --data ../../data.safetensors --json ckpt/graspcaps-breakdown.json")
    w("../../.venv/bin/python breakdown.py --checkpoint ckpt/baseline.pt --data ../../data.safetensors --json ckpt/baseline-breakdown.json")
    w("(cd ../.. && cargo run --release -- evaluate --model models/graspcaps.onnx --views 256 --json) > ckpt/graspcaps-evaluate.json")
    w("(cd ../.. && cargo run --release -- evaluate --model models/baseline.onnx --views 256 --json) > ckpt/baseline-evaluate.json")
    w("../../.venv/bin/python card.py ckpt/graspcaps-metrics.json ckpt/baseline-metrics.json --cost ckpt/cost-paper.json ckpt/cost-cpu.json --models ../graspcaps.onnx ../baseline.onnx --breakdown ckpt/graspcaps-breakdown.json ckpt/baseline-breakdown.json --evaluate ckpt/graspcaps-evaluate.json ckpt/baseline-evaluate.json > ../README.md")
    w("```")
    w("\nTraining resumes from the last checkpoint when interrupted.")
    print("\n".join(out))


if __name__ == "__main__":
    main(sys.argv[1:])
