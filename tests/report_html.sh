#!/usr/bin/env bash
# Renders a report's HTML page in headless Chromium and checks the picture is not blank: the
# page must draw a real share of non-white pixels in many colours (charts, tables, text).
# Usage: tests/report_html.sh path/to/graspcaps
set -euo pipefail
bin="$(realpath "$1")"
cd "$(dirname "$0")/.."
chromium="$(command -v chromium || command -v chromium-browser || true)"
if [ -z "$chromium" ]; then
  echo "report-html: chromium not found" >&2
  exit 1
fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cp trials/*.mcap "$work/"
"$bin" report "$work" --model models/graspcaps.onnx --model models/baseline.onnx --out "$work/out" --format html > /dev/null
"$chromium" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --user-data-dir="$work/profile" --hide-scrollbars --window-size=1200,2400 \
  --screenshot="$work/page.png" "file://$work/out/report.html" > "$work/chromium.log" 2>&1 || {
    cat "$work/chromium.log" >&2
    exit 1
  }
python3 tests/python/png_not_blank.py "$work/page.png"
