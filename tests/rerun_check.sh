#!/usr/bin/env bash
# Reads our Rerun recordings with PyPI's rerun-sdk (its `rerun` command), an independent decoder:
# `replay --rerun FILE.rrd` must verify (`rrd verify`) and hold every entity; `replay
# --rerun-connect` must stream the same into a headless `rerun --save` server, whose file (a
# stream, without rerun's footer) must decode (`rrd print`) with every entity.
# Usage: tests/rerun_check.sh path/to/graspcaps path/to/rerun
set -euo pipefail
bin="$(realpath "$1")"
rerun="$(realpath "$2")"
cd "$(dirname "$0")/.."
work="$(mktemp -d)"
server=""
trap '[ -n "$server" ] && kill -TERM -- "-$server" 2> /dev/null; rm -rf "$work"' EXIT
cp trials/pile.mcap "$work/"
entities=(attempts world/camera world/camera/depth world/scene world/object world/robot
  world/workspace world/grasp/chosen world/grasp/executed world/tool plots/gripper_width
  plots/joints/)
passed=0
failed=0
check() { # name, file, "stream" for a streamed save (rerun writes no footer to those)
  local name="$1" file="$2" kind="${3:-file}"
  if [ "$kind" = file ] && ! "$rerun" rrd verify "$file" > "$work/verify.log" 2>&1; then
    echo "rerun-check: $name: rerun rrd verify failed:" >&2
    cat "$work/verify.log" >&2
    failed=$((failed + 1))
    return
  fi
  # print decodes every chunk and fails on one it cannot read.
  if ! "$rerun" rrd print -v "$file" > "$work/print.log" 2>&1; then
    echo "rerun-check: $name: rerun rrd print failed:" >&2
    tail -5 "$work/print.log" >&2
    failed=$((failed + 1))
    return
  fi
  local missing=()
  # `rrd print` names each chunk's entity as " - /PATH - "; plots/joints/ is a prefix.
  for e in "${entities[@]}"; do
    case "$e" in
      */) grep -qF -- " - /$e" "$work/print.log" || missing+=("$e") ;;
      *) grep -qF -- " - /$e - " "$work/print.log" || missing+=("$e") ;;
    esac
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "rerun-check: $name: missing entities: ${missing[*]}" >&2
    failed=$((failed + 1))
  else
    passed=$((passed + 1))
  fi
}

"$bin" replay "$work/pile.mcap" --rerun "$work/pile.rrd" > /dev/null 2> "$work/replay.log"
check "--rerun file" "$work/pile.rrd"

# A headless server that writes what it receives.
port=$((20000 + RANDOM % 20000))
# Job control on, so the background server does not start with SIGINT ignored: it writes the
# recording's footer when interrupted.
set -m
"$rerun" --port "$port" --save "$work/received.rrd" > "$work/server.log" 2>&1 &
server=$!
set +m
for _ in $(seq 50); do
  (echo > "/dev/tcp/127.0.0.1/$port") 2> /dev/null && break
  sleep 0.2
done
"$bin" replay "$work/pile.mcap" --rerun-connect "rerun+http://127.0.0.1:$port/proxy" > /dev/null 2> "$work/connect.log"
sleep 2
# The `rerun` entry point runs the real server as a child: interrupt the whole group.
kill -INT -- "-$server" 2> /dev/null || true
for _ in $(seq 50); do
  kill -0 "$server" 2> /dev/null || break
  sleep 0.2
done
kill -TERM -- "-$server" 2> /dev/null || true
server=""
check "--rerun-connect" "$work/received.rrd" stream

echo "rerun-check: $passed passed, $failed failed"
[ "$failed" -eq 0 ]
