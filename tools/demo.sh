#!/usr/bin/env bash
# The main job on a fresh machine: set up .venv, install mavplan, plan the paper's 400 km
# scenario and write its mission files and figure to out/, then fly it against the embedded
# simulated vehicle (x500 time) and send a new threat on the route ahead, which mavplan
# replans around. About a minute.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e '.[plot]'
mkdir -p out

# 1. plan: the paper-style table, mission files, figure
.venv/bin/mavplan plan missions/paper-400km.toml \
    -o out/paper-400km.waypoints -o out/paper-400km.plan -o out/paper-400km.geojson \
    --plot out/paper-400km.png
.venv/bin/mavplan show out/paper-400km.waypoints

# 2. fly with replanning: threats are taken on a second link, as from a ground station
THREATS_PORT=${MAVPLAN_DEMO_THREATS_PORT:-14551}
.venv/bin/mavplan fly missions/paper-400km.toml --speedup 500 \
    --threats "udpin:127.0.0.1:${THREATS_PORT}" \
    --events out/fly.jsonl --plot out/fly.png &
fly=$!
trap 'kill $fly 2>/dev/null || true' EXIT
sleep 3
# a 15 km threat (pk_max 0.9) at ENU (106, 190) km, on the planned route ahead
.venv/bin/mavplan threat --connect "udpout:127.0.0.1:${THREATS_PORT}" --wait 10 --repeat 3 \
    add --id 900 --lat 37.70547 --lon 128.20144 --sigma-m 15000 --pk-max 0.9
wait $fly
trap - EXIT
echo "events: out/fly.jsonl; figures: out/paper-400km.png, out/fly.png"
