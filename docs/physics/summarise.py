#!/usr/bin/env python3
"""Tables for docs/simulation.md#what-physics-changed from the logs in this folder.

simulate-*.json: `graspcaps simulate --json` runs (isolated: seeds 1-4, 30 attempts each; piles: seeds
1-3 for the models, 11-13 for the annealing planner, 40 attempts each) with the execution test of
December 2026 (mass, grip, wrench); evaluate-physics.json: `graspcaps evaluate --views 256 --physics
--json`; both with the models trained on the geometric test's labels. The figures before come from
geometric/simulate-*.json (the same commands with the geometric test, the model card's logs until the
models were retrained); those of the models retrained on the weighed test's labels (dataset format 3)
from models/training/logs/ (the card's logs: simulate-*.json, evaluate.json). Prints markdown.
"""
import glob
import json
import math
import os
import sys
from collections import Counter

here = os.path.dirname(os.path.abspath(__file__))
before_dir = os.path.join(here, "geometric")
retrained_dir = os.path.join(here, "..", "..", "models", "training", "logs")


def wilson(k, n, z=1.96):
    if n == 0:
        return (float("nan"),) * 3
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return p, c - h, c + h


def totals(folder, pattern):
    k = n = 0
    reasons = Counter()
    for f in sorted(glob.glob(os.path.join(folder, pattern))):
        d = json.load(open(f))
        k += d["success"]["successes"]
        n += d["success"]["attempts"]
        for a in d["attempts"]:
            if a["outcome"] != "success":
                reasons[a["reason"]] += 1
    return k, n, reasons


def pct(k, n):
    p, lo, hi = wilson(k, n)
    return f"{100 * p:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}] ({k}/{n})"


rows = [
    ("isolated", "annealing", "simulate-annealing-[0-9].json"),
    ("isolated", "baseline model", "simulate-baseline-[0-9].json"),
    ("isolated", "graspcaps model", "simulate-graspcaps-[0-9].json"),
    ("pile", "annealing", "simulate-pile-annealing-*.json"),
    ("pile", "baseline model", "simulate-pile-baseline-*.json"),
    ("pile", "graspcaps model", "simulate-pile-graspcaps-*.json"),
]
print("| scenario | planner | geometric test (before) | with mass and grip | with mass and grip, models retrained on its labels |")
print("|---|---|---|---|---|")
why = Counter()
for scenario, planner, pattern in rows:
    b = totals(before_dir, pattern)
    a = totals(here, pattern)
    r = totals(retrained_dir, pattern)
    if a[1] == 0:
        continue
    why += a[2]
    retrained = "(the same planner)" if planner == "annealing" else (pct(r[0], r[1]) if r[1] else "-")
    print(f"| {scenario} | {planner} | {pct(b[0], b[1]) if b[1] else '-'} | {pct(a[0], a[1])} | {retrained} |")
print()
print("Why the attempts with mass and grip failed (models trained on the geometric labels), all planners together:")
print()
print("| reason | attempts |")
print("|---|---|")
for r, c in why.most_common():
    print(f"| {r} | {c} |")
path = os.path.join(here, "evaluate-physics.json")
if os.path.exists(path):
    d = json.load(open(path))
    print()
    print(f"Execution test against lift and shake, {len(d['views'])} held-out views (`evaluate --physics`), "
          "every chosen grasp (both models and the annealing planner) that reached the wrench stage:")
    print()
    print("| class | grasps | both held | only the execution test | only lift and shake | neither | agreement |")
    print("|---|---|---|---|---|---|---|")
    for a in d["physics"]:
        r = a["agreement"]
        print(f"| {a['class']} | {a['grasps']} | {a['both_held']} | {a['only_quasi_static']} | "
              f"{a['only_dynamic']} | {a['neither']} | {pct(r['successes'], r['attempts'])} |")
    print()
    retrained = os.path.join(retrained_dir, "evaluate.json")
    r = json.load(open(retrained)) if os.path.exists(retrained) else None
    print("| grasps by (views) | success by the execution test | models retrained on its labels |")
    print("|---|---|---|")
    for m in d["models"]:
        s = m["success"]
        n = next((x["success"] for x in (r or {}).get("models", []) if x["model"] == m["model"]), None)
        print(f"| {m['model']} | {pct(s['successes'], s['attempts'])} | {pct(n['successes'], n['attempts']) if n else '-'} |")
    s = d["planner"]
    print(f"| annealing planner | {pct(s['successes'], s['attempts'])} | (the same planner) |")
