#!/usr/bin/env bash
# Browser tests of `pathtracer view`: builds the binary, starts the viewer on a free port,
# runs viewer.test.mjs in headless Chromium (/usr/bin/chromium, Debian's package), then stops
# the server with SIGINT (as Ctrl-C) and checks that it exits cleanly.
#
# Usage: crates/viewer/tests/browser/run.sh [SCENE]
# (default scene: scenes/cornell.dae, which is in the repository). VIEW_FLAGS replaces the
# viewer's flags (default "-r 480 360 -s 64"); SCREENSHOT_SPP (default 64) is how many samples
# per pixel the last screenshot waits for. Screenshots go to target/viewer-screenshots/.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../../../.." && pwd)"
cd "$root"
scene="${1:-scenes/cornell.dae}"
case "$scene" in /*) ;; *) scene="$root/$scene" ;; esac
read -r -a flags <<<"${VIEW_FLAGS:--r 480 360 -s 64}"

if [ ! -x /usr/bin/chromium ] && [ -z "${CHROMIUM:-}" ]; then
  echo "error: /usr/bin/chromium is missing (apt-get install -y chromium)" >&2
  exit 1
fi
cargo build --release --locked -p pathtracer
if [ ! -d "$here/node_modules/playwright-core" ]; then
  (cd "$here" && npm ci --no-audit --no-fund)
fi

port="$(python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
log="$root/target/viewer-screenshots/server.log"
mkdir -p "$root/target/viewer-screenshots"
camdir="$(mktemp -d)"
(cd "$camdir" && exec "$root/target/release/pathtracer" view "$scene" --no-open --port "$port" "${flags[@]}") \
  >"$log" 2>&1 &
server=$!
cleanup() { kill "$server" 2>/dev/null || true; rm -rf "$camdir"; }
trap cleanup EXIT

url="http://127.0.0.1:$port/"
for _ in $(seq 1 100); do
  if curl -fsS -o /dev/null "$url" 2>/dev/null; then break; fi
  if ! kill -0 "$server" 2>/dev/null; then cat "$log" >&2; echo "error: the viewer did not start" >&2; exit 1; fi
  sleep 0.2
done

status=0
VIEWER_URL="$url" SCREENSHOT_DIR="$root/target/viewer-screenshots" node "$here/viewer.test.mjs" || status=$?

# Ctrl-C: the server must stop by itself, promptly and with status 0.
kill -INT "$server"
for _ in $(seq 1 50); do
  if ! kill -0 "$server" 2>/dev/null; then break; fi
  sleep 0.1
done
if kill -0 "$server" 2>/dev/null; then
  echo "FAIL the viewer did not stop within 5 s of SIGINT" >&2
  status=1
else
  code=0
  wait "$server" || code=$?
  if [ "$code" -ne 0 ]; then echo "FAIL the viewer exited with status $code after SIGINT" >&2; cat "$log" >&2; status=1
  else echo "ok   Ctrl-C stops the server cleanly"; fi
fi
exit "$status"
