"""Classification in replay against the simulator's truth: for each attempt of a simulated log,
the class `graspcaps replay --json` predicted for the grasped object against the class of the
object `graspcaps simulate --json` records for it (the object the grasp was planned on and
executed against).

    python replay_classes.py --label "graspcaps pile11 auto" SIM.json REPLAY.json [--confusion]

Prints one line, `LABEL correct/attempts mean M ms max X ms` (the format of
logs/replay-classification.txt), and with --confusion the true -> predicted pairs that differ.
With --segments TRUTH.json (`cargo run --release --example segment_truth -- LOG.mcap`) it also
splits the attempts by their segment: good when at least half of its points are the grasped
object's and it holds at least half of that object's points above the table, else bad; one line
`LABEL good segments: right/n; bad segments: right/n`. Standard library only.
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
    ap.add_argument("--segments", metavar="TRUTH", help="segment_truth's JSON for the same log")
    args = ap.parse_args()
    with open(args.sim) as f:
        sim = json.load(f)
    with open(args.replay) as f:
        replay = json.load(f)
    pairs, ms = score(sim, replay)
    right = sum(t == p for t, p in pairs)
    print(f"{args.label} {right}/{len(pairs)} mean {sum(ms) / max(len(ms), 1):.0f} ms max {max(ms, default=0):.0f} ms".strip())
    if args.segments:
        with open(args.segments) as f:
            truth = {a["attempt"]: a for a in json.load(f)["attempts"]}
        keys = sorted(a["attempt"] for a in sim["attempts"])
        if set(truth) != set(keys):
            raise SystemExit(f"{args.segments} is not of the same log as {args.sim}")
        good = {k: truth[k]["own"] is not None and truth[k]["own"] >= 0.5 and truth[k]["seen"] >= 0.5 for k in keys}
        cells = []
        for name, flag in (("good", True), ("bad", False)):
            ks = [i for i, k in enumerate(keys) if good[k] == flag]
            cells.append(f"{name} segments: {sum(pairs[i][0] == pairs[i][1] for i in ks)}/{len(ks)}")
        print(f"{args.label} " + "; ".join(cells))
    if args.confusion:
        for (t, p), n in collections.Counter(x for x in pairs if x[0] != x[1]).most_common():
            print(f"  {t} -> {p}: {n}", file=sys.stderr)


if __name__ == "__main__":
    main()
