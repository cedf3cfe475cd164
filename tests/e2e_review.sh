#!/usr/bin/env bash
# End-to-end: the real binary's review UI in tmux. Labels three attempts with send-keys, reads
# the statistics screen with capture-pane, quits, and checks the journal on disk.
# Usage: tests/e2e_review.sh PATH/TO/graspcaps
set -uo pipefail
bin="$(realpath "$1")"
cd "$(dirname "$0")/.."
work="$(mktemp -d)"
cp trials/isolated.mcap "$work/"
session="graspcaps-e2e-$$"
passed=0
failed=0
check() {
  if eval "$2"; then passed=$((passed + 1)); echo "ok   $1"; else failed=$((failed + 1)); echo "FAIL $1"; fi
}
pane() { tmux capture-pane -p -t "$session"; }
wait_for() {
  for _ in $(seq 1 150); do
    pane | grep -q -- "$1" && return 0
    sleep 0.2
  done
  echo "timed out waiting for: $1"
  pane
  return 1
}
tmux kill-session -t "$session" 2>/dev/null
tmux new-session -d -s "$session" -x 110 -y 32 "$bin review $work/isolated.mcap; echo EXITED \$?; sleep 60"
check "the UI starts" 'wait_for "graspcaps review"'
check "the list shows the attempts" 'wait_for "showing 10 of 10"'
tmux send-keys -t "$session" s
tmux send-keys -t "$session" j f
tmux send-keys -t "$session" j x
check "three attempts labelled" 'wait_for "3 labelled"'
tmux send-keys -t "$session" 3
check "statistics screen" 'wait_for "Grasp success"'
stats="$(pane)"
check "statistics count the operator's two verdicts" 'grep -q "2 operator" <<<"$stats"'
check "the rest come from the recorded outcomes" 'grep -q "7 recorded" <<<"$stats"'
check "the skipped attempt has no outcome" 'grep -q "1 without outcome" <<<"$stats"'
tmux send-keys -t "$session" 1 '?'
check "help overlay" 'wait_for "Keys (Esc or ? closes)"'
tmux send-keys -t "$session" Escape q
check "quits cleanly" 'wait_for "EXITED 0"'
journal="$work/isolated.mcap.labels.jsonl"
check "journal has three lines" '[ "$(wc -l < "$journal")" -eq 3 ]'
check "journal order and verdicts" 'python3 - "$journal" <<PY
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
assert [(l["attempt"], l["label"]["verdict"]) for l in lines] == [(1, "success"), (2, "failure"), (3, "skip")], lines
PY'
check "lock released" '[ ! -e "$work/isolated.mcap.labels.lock" ]'
tmux kill-session -t "$session" 2>/dev/null
# Labels that cannot be saved (a folder where the journal goes): refused, shown, exit non-zero.
cp trials/isolated.mcap "$work/stuck.mcap"
mkdir "$work/stuck.mcap.labels.jsonl"
tmux new-session -d -s "$session" -x 110 -y 32 "$bin review $work/stuck.mcap; echo EXITED \$?; sleep 60"
check "unsaved: the UI says so" 'wait_for "LABELS NOT SAVED"'
tmux send-keys -t "$session" s
check "unsaved: the label is refused, naming the file" 'wait_for "stuck.mcap: the label was not saved"'
tmux send-keys -t "$session" q
check "unsaved: exits non-zero" 'wait_for "EXITED 1"'
check "unsaved: the error names the journal" 'tmux capture-pane -p -J -t "$session" | tr -d "\\n" | grep -q "stuck.mcap.labels.jsonl"'
tmux kill-session -t "$session" 2>/dev/null
rm -rf "$work"
echo "e2e-review: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
