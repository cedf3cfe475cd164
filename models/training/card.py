"""Writes models/README.md (the model card) from the training metrics, so every figure in it
comes from the held-out evaluation train.py recorded.

    python card.py logs/graspcaps-metrics.json logs/baseline-metrics.json > ../README.md
"""

import json
import sys

import net
import train


def table(conf):
    head = "| true \\ predicted | " + " | ".join(c[:6] for c in net.CLASSES) + " |"
    sep = "|---" * (len(net.CLASSES) + 1) + "|"
    rows = [f"| {net.CLASSES[i]} | " + " | ".join(str(v) for v in row) + " |" for i, row in enumerate(conf)]
    return "\n".join([head, sep] + rows)


def main(paths):
    runs = [json.load(open(p)) for p in paths]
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
    w("- widths, k, the strided k-NN and the epochs: the paper-size network was measured (in the issue that")
    w("  set this work, not re-measured here) at about 20 s per batch-16 step on these two cores, 97 minutes")
    w("  an epoch; the `cpu` preset ran at 0.35 s per classification step and 0.2 s per grasping step here.")
    w("- learning rate 1e-3 instead of 1e-5: with a dozen epochs the paper's rate would barely move the")
    w("  weights (a choice, not compared here).")
    w("- quality through a sigmoid and width as 0.08 m x sigmoid (the paper's heads are linear): keeps")
    w("  both in their physical range. The width loss is the squared error in millimetres (x alpha = 0.001).")
    w("- the baseline's classifier is trained with cross-entropy on its softmax (the margin loss is for capsules).\n")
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
    w("../../.venv/bin/python card.py ckpt/graspcaps-metrics.json ckpt/baseline-metrics.json > ../README.md")
    w("```")
    w("\nTraining resumes from the last checkpoint when interrupted.")
    print("\n".join(out))


if __name__ == "__main__":
    main(sys.argv[1:])
