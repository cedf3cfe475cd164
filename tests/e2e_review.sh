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
# Following a log while it is recorded: a simulated log in 64 KiB chunks, its first 40% (cut
# mid-record) and then the rest appended as a recorder would. A label set meanwhile is kept once
# the recording is complete.
"$bin" simulate --scenario isolated --attempts 4 --seed 1 --chunk-size 65536 --out "$work/full.mcap" > /dev/null
size="$(stat -c %s "$work/full.mcap")"
head -c $((size * 2 / 5)) "$work/full.mcap" > "$work/live.mcap"
tmux new-session -d -s "$session" -x 110 -y 32 "$bin review --no-model --follow $work/live.mcap; echo EXITED \$?; sleep 60"
check "follow: the UI starts on the partial log" 'wait_for "graspcaps review"'
check "follow: the attempt being recorded is shown as ongoing" 'wait_for "ongoing"'
tmux send-keys -t "$session" s
check "follow: a label while recording" 'wait_for "1 labelled"'
pid="$(tmux list-panes -t "$session" -F "#{pane_pid}")"
app="$(pgrep -P "$pid" -f "graspcaps review" | head -1)"
ticks() { awk '{print $14 + $15}' "/proc/$app/stat"; }
before="$(ticks)"; sleep 5; after="$(ticks)"
hz="$(getconf CLK_TCK)"
idle_pct="$(python3 -c "print(round(100 * ($after - $before) / $hz / 5, 1))")"
echo "     follow: idle CPU ${idle_pct}% of one core over 5 s"
check "follow: idle below 5% of one core" 'python3 -c "import sys; sys.exit(0 if $idle_pct < 5 else 1)"'
t0="$(date +%s.%N)"
tail -c +$((size * 2 / 5 + 1)) "$work/full.mcap" >> "$work/live.mcap"
check "follow: the rest of the attempts appear" 'wait_for "showing 4 of 4"'
t1="$(date +%s.%N)"
shown_s="$(python3 -c "print(round($t1 - $t0, 2))")"
echo "     follow: appended attempts shown after ${shown_s} s"
check "follow: shown within 1 s" 'python3 -c "import sys; sys.exit(0 if $shown_s < 1 else 1)"'
check "follow: nothing left ongoing" '! pane | grep -q "ongoing"'
tmux send-keys -t "$session" q
check "follow: quits cleanly" 'wait_for "EXITED 0"'
tmux kill-session -t "$session" 2>/dev/null
# Opened again, finished: the label made while it was recorded is there.
tmux new-session -d -s "$session" -x 110 -y 32 "$bin review --no-model $work/live.mcap; echo EXITED \$?; sleep 60"
check "follow: the label made while recording holds on the finished log" 'wait_for "4 attempts, 1 labelled"'
tmux send-keys -t "$session" q
check "follow: the journal line records the length it was made at" 'python3 - "$work/live.mcap.labels.jsonl" <<PY
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
assert len(lines) == 1 and lines[0]["log_len"] < $size, lines
PY'
tmux kill-session -t "$session" 2>/dev/null
# A log that cannot be opened is listed with its error; the others still load.
printf 'not an mcap file' > "$work/broken.mcap"
cp trials/isolated.mcap "$work/good.mcap"
tmux new-session -d -s "$session" -x 110 -y 32 "$bin review --no-model $work/good.mcap $work/broken.mcap; echo EXITED \$?; sleep 60"
check "broken log: the others load" 'wait_for "showing 10 of 10"'
check "broken log: its error is shown, naming it" 'wait_for "not opened: .*broken.mcap"'
tmux send-keys -t "$session" q
check "broken log: quits cleanly" 'wait_for "EXITED 0"'
tmux kill-session -t "$session" 2>/dev/null
# When no log opens, the UI ends with their errors and a failing status.
tmux new-session -d -s "$session" -x 110 -y 32 "$bin review --no-model $work/broken.mcap; echo EXITED \$?; sleep 60"
check "no log opens: the error names it" 'wait_for "broken.mcap"'
check "no log opens: exits non-zero" 'wait_for "EXITED [1-9]"'
tmux kill-session -t "$session" 2>/dev/null
rm -rf "$work"
echo "e2e-review: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
