#!/usr/bin/env bash
# train.py under torchrun: two processes (DDP, gloo on CPU) against one, on a small dataset, one
# classification and one grasping epoch each. Both must finish and write a checkpoint and metrics;
# the two runs see the same batches (the global batch is split), so their losses must be close
# (not equal: batch norm sees half a batch per process). Usage: check_ddp.sh PYTHON GRASPCAPS
set -euo pipefail
py="$1"; bin="$2"
here="$(cd "$(dirname "$0")" && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$bin" dataset --per-class 8 --out "$tmp/d.safetensors" 2> /dev/null
torchrun="$(dirname "$py")/torchrun"
(cd "$here" && "$py" train.py --data "$tmp/d.safetensors" --arch graspcaps --out "$tmp/one" --epochs 1 1 --threads 1 --seed 3) > "$tmp/one.log"
(cd "$here" && "$torchrun" --nproc-per-node 2 train.py --data "$tmp/d.safetensors" --arch graspcaps --out "$tmp/two" --epochs 1 1 --threads 1 --seed 3) > "$tmp/two.log" 2> "$tmp/two.err"
"$py" - "$tmp/one/graspcaps-metrics.json" "$tmp/two/graspcaps-metrics.json" <<'PY'
import json, sys
one, two = (json.load(open(p)) for p in sys.argv[1:])
assert one["processes"] == 1 and two["processes"] == 2, (one["processes"], two["processes"])
for a, b in zip(one["history"], two["history"]):
    rel = abs(a["loss"] - b["loss"]) / max(abs(a["loss"]), 1e-9)
    print(f"epoch {a['epoch']} ({a['phase']}): loss {a['loss']:.4f} on 1 process, {b['loss']:.4f} on 2 (relative difference {rel:.3f})")
    assert rel < 0.25, "the two runs diverge"
print("ddp check: ok")
PY
