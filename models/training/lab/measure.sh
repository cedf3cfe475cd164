#!/usr/bin/env bash
# Issue 32's measurement: the whole loop on a simulated stand-in for a lab (the eight kitchen
# objects of lab.toml, which no built-in object or family resembles):
#
#   simulate the lab's isolated trials with the shipped GraspCaps (its classes and outcomes are
#   recorded in the logs, as an operator's labels would be) -> export-training (whole logs held
#   out) -> finetune.py from the shipped ONNX, with the original dataset's views replayed ->
#   report both models on the held-out logs (paired classification test) -> simulate the held-out
#   seeds again with the tuned model (paired execution success) -> the built-in objects' held-out
#   views before and after (finetune.py's replay figures).
#
#   models/training/lab/measure.sh WORK [LOGS]
#
# WORK: a scratch folder (logs, exported set, replay dataset, the tuned model). LOGS: where the
# figures go (default models/training/logs/lab). Needs the release binary (cargo build --release)
# and a Python with models/training/requirements.txt (PYTHON, default python3). Environment:
# SEEDS (simulated logs, default 16), FIRST_SEED (the first log's seed, default 1), ATTEMPTS (per
# log, default 30), HOLDOUT (share of the logs held out, default 0.4), EPOCHS (default 4),
# REPLAY_PER_CLASS (dataset views per class for the replay set, default 100), REPLAY_SHARE (of
# every batch, default 0.75), LR (default 0.000125, finetune.py's), CAMERA (default d435-640: one
# rig, as a lab has).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../../.." && pwd)"
work="$(mkdir -p "$1" && cd "$1" && pwd)"
logs="${2:-$root/models/training/logs/lab}"
mkdir -p "$logs"
logs="$(cd "$logs" && pwd)"
bin="${GRASPCAPS:-${CARGO_TARGET_DIR:-$root/target}/release/graspcaps}"
py="${PYTHON:-python3}"
seeds="${SEEDS:-16}" attempts="${ATTEMPTS:-30}" holdout="${HOLDOUT:-0.4}" epochs="${EPOCHS:-4}"
per_class="${REPLAY_PER_CLASS:-100}" share="${REPLAY_SHARE:-0.75}" camera="${CAMERA:-d435-640}"
lr="${LR:-0.000125}" first="${FIRST_SEED:-1}"
shipped="$root/models/graspcaps.onnx"
timed() { # label, command...: runs it, appends "label seconds" to timings.txt
  local label="$1" t0
  shift
  t0=$(date +%s.%N)
  "$@"
  echo "$label $(echo "$(date +%s.%N) - $t0" | bc)" >> "$logs/timings.txt"
}
: > "$logs/timings.txt"

"$py" "$here/generate.py"
mkdir -p "$work/trials" "$work/before" "$work/after"
sim() { # seed, model, folder
  "$bin" simulate --scenario isolated --catalog "$here/lab.toml" --only-catalog --camera "$camera" \
    --attempts "$attempts" --seed "$1" --model "$2" --out "$3/lab-$1.mcap" --json > "$3/lab-$1.json"
}
simulate_all() { # the lab's trials (kept when WORK has them from an earlier run)
  for s in $(seq "$first" $((first + seeds - 1))); do
    [ -f "$work/trials/lab-$s.json" ] || sim "$s" "$shipped" "$work/trials"
  done
}
timed simulate simulate_all

timed export "$bin" export-training "$work/trials" --holdout "$holdout" --out "$work/lab.safetensors" \
  --json > "$logs/export.json"
mapfile -t held < <("$py" -c 'import json,sys; print("\n".join(json.load(open(sys.argv[1]))["held_out_logs"]))' "$logs/export.json")

if [ ! -f "$work/replay.safetensors" ]; then
  timed replay-dataset "$bin" dataset --per-class "$per_class" --seed 1 --out "$work/replay.safetensors" \
    > "$logs/replay-dataset.log" 2>&1
fi

rm -rf "$work/tuned"
(cd "$root/models/training" && timed finetune "$py" finetune.py --data "$work/lab.safetensors" \
  --from "$shipped" --out "$work/tuned" --replay "$work/replay.safetensors" --replay-share "$share" --epochs "$epochs" --lr "$lr") \
  > "$logs/finetune.log" 2>&1
cp "$work/tuned/README.md" "$logs/finetune-card.md"
cp "$work/tuned/"*metrics*.json "$logs/" 2> /dev/null || true

# Classification, paired, on the held-out logs (each attempt replayed by both models).
"$bin" report "${held[@]}" --model "$shipped" --model "$work/tuned/graspcaps.onnx" \
  --out "$logs/report-held-out" --format md,json > "$logs/report-held-out.txt"

# Execution success, paired: the held-out seeds simulated again with the tuned model.
for log in "${held[@]}"; do
  s="$(basename "$log" .mcap)"
  s="${s#lab-}"
  cp "$work/trials/lab-$s.json" "$work/before/"
  sim "$s" "$work/tuned/graspcaps.onnx" "$work/after"
done
"$py" "$here/paired.py" "$work/before" "$work/after" "$logs/report-held-out/report.json" \
  "$work/tuned" > "$logs/summary.txt"
cat "$logs/summary.txt"
