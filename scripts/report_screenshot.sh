#!/bin/sh
# The lab report of a whole session on the simulator, as HTML, and a screenshot of it in
# headless Chromium (Debian's `chromium` package): issue 17's check that the report
# looks right in a real browser. Usage: scripts/report_screenshot.sh [NXTSCOPE] [OUT.png]
# (default: target/release/nxtscope, docs/figures/report-html.png).
set -eu
bin=${1:-target/release/nxtscope}
png=${2:-docs/figures/report-html.png}
dir=$(mktemp -d)
"$bin" run speed-reg --hold 3..3.5 --out "$dir/speedreg.csv" >/dev/null
"$bin" run relay --out "$dir/relay.csv" >/dev/null
"$bin" run zn-search --out "$dir/znsearch.csv" >/dev/null
"$bin" run position --kp 2.995 --ki 29.947 --kd 0.0749 --max-overshoot 30 --out "$dir/position.csv" >/dev/null
"$bin" run identify --out "$dir/identify.csv" >/dev/null
"$bin" run speed-identify --out "$dir/speed.csv" >/dev/null
"$bin" run validate --kp 1.08264 --ki 0 --kd 0.0310422 --d-on-measurement --setpoint 100 \
    --max-rise 0.2 --max-overshoot 1 --out "$dir/validate.csv" >/dev/null
"$bin" run cross-coupled --out "$dir/cross.csv" >/dev/null
"$bin" report "$dir" -o "$dir/report.html"
# No network: the flags keep Chromium from reaching for Google's hosts.
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
    --disable-background-networking --disable-component-update --disable-sync \
    --user-data-dir="$dir/chromium" --hide-scrollbars --window-size=1000,2400 \
    --screenshot="$png" "file://$dir/report.html" 2>/dev/null
echo "report: $dir/report.html; screenshot: $png"
