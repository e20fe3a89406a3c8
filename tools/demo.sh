#!/usr/bin/env bash
# The main job on a fresh machine: set up .venv, install mavplan, plan the paper's 400 km
# scenario and write its mission files and figure to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip >/dev/null
.venv/bin/python -m pip install -q -e '.[plot]'
mkdir -p out
.venv/bin/mavplan plan missions/paper-400km.toml \
    -o out/paper-400km.waypoints -o out/paper-400km.plan -o out/paper-400km.geojson \
    --plot out/paper-400km.png
.venv/bin/mavplan show out/paper-400km.waypoints
