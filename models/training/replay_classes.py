"""Classification in replay against the simulator's truth: for each attempt of a simulated log,
the class `graspcaps replay --json` predicted for the grasped object against the class of the
object `graspcaps simulate --json` records for it (the object the grasp was planned on and
executed against).

    python replay_classes.py --label "graspcaps pile11 auto" SIM.json REPLAY.json [--confusion]

Prints one line, `LABEL correct/attempts mean M ms max X ms` (the format of
logs/replay-classification.txt), and with --confusion the true -> predicted pairs that differ.
Standard library only.
"""

import argparse
import collections
import json
import sys


def score(sim, replay):
    truth = {a["attempt"]: a["class"] for a in sim["attempts"]}
    got = {a["attempt"]: a for a in replay["attempts"]}
    if set(truth) != set(got):
        raise SystemExit(f"the logs differ: simulate has attempts {sorted(truth)[:5]}..., replay {sorted(got)[:5]}...")
    pairs = [(truth[k], got[k]["predicted_class"]) for k in sorted(truth)]
    ms = [got[k]["ms"] for k in sorted(truth)]
    return pairs, ms


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("sim")
    ap.add_argument("replay")
    ap.add_argument("--label", default="")
    ap.add_argument("--confusion", action="store_true")
    args = ap.parse_args()
    with open(args.sim) as f:
        sim = json.load(f)
    with open(args.replay) as f:
        replay = json.load(f)
    pairs, ms = score(sim, replay)
    right = sum(t == p for t, p in pairs)
    print(f"{args.label} {right}/{len(pairs)} mean {sum(ms) / max(len(ms), 1):.0f} ms max {max(ms, default=0):.0f} ms".strip())
    if args.confusion:
        for (t, p), n in collections.Counter(x for x in pairs if x[0] != x[1]).most_common():
            print(f"  {t} -> {p}: {n}", file=sys.stderr)


if __name__ == "__main__":
    main()
