#!/usr/bin/env bash
# Issue 32's loop as a test (tests/run runs it): measure.sh on a small case, then check_loop.py
# checks every step's promise, and check_errors.py that finetune.py refuses bad input on that run's
# files. Six lab logs of twenty attempts (two held out), two epochs with a small replay set; a few
# minutes on 2 cores.
#
#   models/training/lab/loop_test.sh BIN PYTHON WORK
#
# BIN: the graspcaps binary; PYTHON: one with models/training/requirements.txt; WORK: a scratch
# folder (emptied first).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
bin="$(cd "$(dirname "$1")" && pwd)/$(basename "$1")" py="$2" work="$3"
rm -rf "$work"
mkdir -p "$work"
GRASPCAPS="$bin" PYTHON="$py" SEEDS=6 ATTEMPTS=20 HOLDOUT=0.34 EPOCHS=2 REPLAY_PER_CLASS=4 \
  "$here/measure.sh" "$work/run" "$work/logs" > "$work/measure.log" 2>&1 \
  || { tail -40 "$work/measure.log"; echo "loop_test.sh: measure.sh failed (log: $work/measure.log)"; exit 1; }
"$py" "$here/check_loop.py" "$work/run" "$work/logs"
"$py" "$here/check_errors.py" "$work/run"
