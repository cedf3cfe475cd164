#!/usr/bin/env python3
"""The lab measurement's figures (measure.sh), computed from what the run wrote:

    paired.py BEFORE_DIR AFTER_DIR REPORT_JSON TUNED_DIR

BEFORE_DIR / AFTER_DIR: `simulate --json` outputs of the held-out seeds with the shipped and the
tuned model (lab-SEED.json each). Attempts are paired by seed and index, only where both runs met
the same object (the scene is drawn from the seed; a planner that draws other random numbers would
change the next scene, and such pairs are counted and dropped). REPORT_JSON: `report --model A
--model B` on the held-out logs (its paired classification). TUNED_DIR: finetune.py's output (its
metrics: the original dataset's held-out views before and after).
"""
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from card import mcnemar, paired_outcomes  # noqa: E402


def attempts(path):
    with open(path) as f:
        data = json.load(f)
    return data["attempts"]


def main():
    before_dir, after_dir, report_path, tuned = sys.argv[1:5]
    n = both = only_before = only_after = dropped = 0
    for name in sorted(os.listdir(after_dir)):
        if not name.endswith(".json"):
            continue
        a, b = attempts(os.path.join(before_dir, name)), attempts(os.path.join(after_dir, name))
        k, w, x, y, other = paired_outcomes(a, b)
        n, both, only_before, only_after, dropped = n + k, both + w, only_before + x, only_after + y, dropped + other
    print("Lab objects (models/training/lab/lab.toml), held-out logs; computed by paired.py")
    print()
    if n:
        print(f"execution success, simulated, paired attempts: shipped {100 * (both + only_before) / n:.1f}% -> "
              f"tuned {100 * (both + only_after) / n:.1f}% of {n} (only shipped {only_before}, only tuned "
              f"{only_after}, exact McNemar p = {mcnemar(only_before, only_after):.3g}; "
              f"{dropped} attempts unpaired: another object)")
    with open(report_path) as f:
        report = json.load(f)
    for m in report["per_model"]:
        r = m["accuracy"]
        print(f"class accuracy, held-out attempts, {m['model']}: {r['successes']}/{r['attempts']}"
              + (f" = {100 * r['rate']:.1f}%" if r["rate"] is not None else ""))
        for cls, rc in m["accuracy_per_class"].items():
            print(f"    {cls:<20} {rc['successes']}/{rc['attempts']}")
    for p in report["paired_classification"]:
        print(f"paired classification {p['a']} vs {p['b']}: both right {p['both_right']}, only the first "
              f"{p['only_a']}, only the second {p['only_b']}, neither {p['neither']}, exact McNemar p = {p['p_value']:.3g}")
    metrics = os.path.join(tuned, "graspcaps-metrics.json")
    with open(metrics) as f:
        ft = json.load(f)["finetune"]
    for key, name in (("attempts", "held-out attempts (one permutation, finetune.py)"),
                      ("replay", "original dataset's held-out views")):
        if key in ft["before"]:
            b, a = ft["before"][key], ft["after"][key]
            print(f"{name}: {100 * b['accuracy']:.1f}% -> {100 * a['accuracy']:.1f}% of {b['samples']}")
    print(f"fine-tuning: {ft['attempts']} training attempts, {ft['epochs']} epochs, {ft['seconds'] / 60:.1f} min")


if __name__ == "__main__":
    main()
