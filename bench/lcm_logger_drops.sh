#!/usr/bin/env bash
# lcm-logger's drops against the kernel's UDP receive buffer limit (issue 24 part 6, docs/lcm.md):
# a lockstep hover over udpm is recorded by lcm-logger while net.core.rmem_max is set to each
# value given (bytes; root needed to set it), and the events in the log are compared with the
# messages the two programs say they published. Prints one line per limit. Restores the limit.
#   bench/lcm_logger_drops.sh [BUILD_DIR] [RMEM_MAX ...]    (default: build 212992 2097152 8388608)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}; shift || true
limits=("$@"); [ ${#limits[@]} -gt 0 ] || limits=(212992 2097152 8388608)
bin=$build/examples
py=.venv/bin/python
urdf=examples/models/firefly.urdf
old=$(cat /proc/sys/net/core/rmem_max)
trap 'sysctl -q -w net.core.rmem_max=$old' EXIT
port=7741
for lim in "${limits[@]}"; do
  sysctl -q -w net.core.rmem_max="$lim"
  url="udpm://239.255.76.67:$port?ttl=0"; prefix="DROPS_$$_"
  log=$(mktemp /tmp/drops.XXXXXX.lcmlog); rm -f "$log"
  lcm-logger ${LOGGER_FLAGS:--q} -c "${prefix}.*" --lcm-url="$url${LOGGER_URL_EXTRA:-}" "$log" 2> /tmp/drops_logger.err &
  logger=$!
  sleep 0.5
  "$bin/flatrate-autopilot" --urdf $urdf --scenario hover --duration 10 --settle 1 --url "$url" --prefix "$prefix" \
    --exit-after-silence 1 > /tmp/drops_ap.json &
  ap=$!
  "$bin/flatrate-sim" --urdf $urdf --scenario hover --duration 10 --settle 1 --url "$url" --prefix "$prefix" \
    > /tmp/drops_sim.json
  wait $ap
  sleep 0.5; kill -INT $logger; wait $logger || true
  sent=$($py - "$log" <<'PY'
import json, sys
import lcm
sim = json.load(open("/tmp/drops_sim.json")); ap = json.load(open("/tmp/drops_ap.json"))
n = sum(1 for _ in lcm.EventLog(sys.argv[1], "r"))
sent = sim["messages_sent"] + ap["messages_sent"]
print(f"{sent} {n} {sent - n} {100.0 * (sent - n) / sent:.2f} {sim['realtime_factor']}")
PY
)
  read -r total logged lost pct rtf <<< "$sent"
  warn=$(grep -c -i "buffer" /tmp/drops_logger.err || true)
  echo "rmem_max $lim B: published $total, logged $logged, lost $lost ($pct %), flight at ${rtf}x real time, logger buffer warnings $warn"
  rm -f "$log"
  port=$((port + 1))
done
