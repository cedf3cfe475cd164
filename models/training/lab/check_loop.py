#!/usr/bin/env python3
"""Checks a run of the whole fine-tuning loop (`measure.sh WORK LOGS`, small in the test suite:
`loop_test.sh`) did what each step promises, from what the steps wrote:

    check_loop.py WORK LOGS

- export-training held whole logs out (no log on both sides) and exported attempts for training;
- finetune.py trained on exactly those attempts and wrote a model with its card section, which
  `graspcaps report` loaded (the contract is checked at load) beside the shipped one;
- the report paired both models on the same held-out attempts, and the tuned one names more of the
  lab's held-out attempts right than the shipped one (the point of fine-tuning);
- every held-out seed was simulated again with the tuned model, meeting the same objects.

Exits non-zero naming the first promise broken.
"""
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from card import paired_outcomes  # noqa: E402


def fail(message):
    raise SystemExit(f"check_loop.py: {message}")


def read(path):
    try:
        with open(path) as f:
            return f.read()
    except OSError as e:
        fail(f"{path}: {e}")


def load(path):
    try:
        return json.loads(read(path))
    except ValueError as e:
        fail(f"{path}: {e}")


def main():
    work, logs = sys.argv[1:3]
    export = load(os.path.join(logs, "export.json"))
    held = set(export["held_out_logs"])
    training = export.get("train")
    if not held:
        fail("export-training held no log out")
    if not training:
        fail(f"export-training exported no training attempt: {export}")
    metrics = load(os.path.join(work, "tuned", "graspcaps-metrics.json"))["finetune"]
    if metrics["attempts"] != training:
        fail(f"finetune.py trained on {metrics['attempts']} attempts, export-training wrote {training}")
    card = read(os.path.join(work, "tuned", "README.md"))
    if "fine-tuned from" not in card:
        fail("the tuned model's card has no fine-tuning section")
    report = load(os.path.join(logs, "report-held-out", "report.json"))
    models = report["per_model"]
    if len(models) != 2:
        fail(f"the report compares {len(models)} models, not the shipped and the tuned one")
    shipped, tuned = (m["accuracy"] for m in models)
    if shipped["attempts"] != tuned["attempts"] or shipped["attempts"] == 0:
        fail(f"the models were not scored on the same held-out attempts: {shipped} / {tuned}")
    if tuned["successes"] <= shipped["successes"]:
        fail(f"the tuned model names {tuned['successes']} of {tuned['attempts']} held-out attempts right, "
             f"the shipped one {shipped['successes']}: fine-tuning taught it nothing")
    pairs = report["paired_classification"]
    if len(pairs) != 1 or pairs[0]["both_right"] + pairs[0]["only_a"] + pairs[0]["only_b"] + pairs[0]["neither"] != shipped["attempts"]:
        fail(f"the paired classification does not cover the held-out attempts: {pairs}")
    seeds = 0
    for log in held:
        name = os.path.basename(log)[: -len(".mcap")] + ".json"
        before = load(os.path.join(work, "before", name))["attempts"]
        after = load(os.path.join(work, "after", name))["attempts"]
        n, _, _, _, other = paired_outcomes(before, after)
        if n == 0 or other:
            fail(f"{name}: the tuned model's simulation met other objects ({other} of {len(after)} unpaired)")
        seeds += 1
    print(f"check_loop.py: {training} attempts exported for training, {len(held)} logs held out; "
          f"class on the held-out attempts {shipped['successes']} -> {tuned['successes']} of {tuned['attempts']}; "
          f"{seeds} held-out seeds simulated again with the tuned model")


if __name__ == "__main__":
    main()
