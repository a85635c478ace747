#!/bin/sh
# Run every benchmark of bench/ with its defaults; figures go to stdout and bench/results/*.json.
# Usage (from anywhere):  bench/run_all.sh
# Benchmarks are not tests: nothing here asserts a timing.  Run on an otherwise idle machine
# and compare figures of one run with each other (ratios), not across machines.
set -e
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
. .venv/bin/activate
. install/setup.sh
set -u
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
echo "== bench/transport_floor.py"
python bench/transport_floor.py
echo "== bench/core_costs.py"
python bench/core_costs.py
if [ -f bench/graph_lockstep.py ]; then
    echo "== bench/graph_lockstep.py"
    python bench/graph_lockstep.py
fi
