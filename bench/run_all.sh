#!/bin/sh
# Run every benchmark of bench/ in one go, the transport floor first; figures go to stdout and
# bench/results/*.json.  Usage (from anywhere):  bench/run_all.sh     (about 15 minutes)
# Benchmarks are not tests: nothing here asserts a timing.  Run on an otherwise idle machine
# and compare figures of one run with each other (ratios), not across machines.
set -e
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
. .venv/bin/activate
. install/setup.sh
set -u
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
R=bench/results
echo "== bench/transport_floor.py"
python bench/transport_floor.py
echo "== bench/core_costs.py"
python bench/core_costs.py
echo "== bench/model_costs.py"
python bench/model_costs.py
echo "== bench/mujoco_costs.py"
python bench/mujoco_costs.py
# Lockstep throughput with the recorder: each process layout with each executor.
for layout in container processes; do
    for executor in events single; do
        echo "== bench/graph_lockstep.py --layout $layout --executor $executor"
        python bench/graph_lockstep.py --duration 10 --layout "$layout" --executor "$executor" \
            --out "$R/graph_lockstep_${layout}_${executor}.json"
    done
done
# Bag size and recorder CPU with chunk compression (the runner's default layout and executor).
for robot in puma560_3dof panda; do
    echo "== bench/graph_lockstep.py --robot $robot"
    python bench/graph_lockstep.py --duration 10 --robot "$robot" \
        --out "$R/graph_lockstep_robot_${robot}.json"
done
for compression in zstd lz4; do
    echo "== bench/graph_lockstep.py --compression $compression"
    python bench/graph_lockstep.py --duration 10 --compression "$compression" \
        --out "$R/graph_lockstep_${compression}.json"
done
# Real time at 1 kHz for 60 s: the runner's default (SCHED_FIFO 50, CPU wake-up latency
# request 0 us, idle spinners where the kernel has no cpuidle driver), without the latency
# request, without the spinners, at normal priority, and one process per node.
echo "== bench/graph_realtime.py"
python bench/graph_realtime.py --duration 60
echo "== bench/graph_realtime.py --cpu-latency off"
python bench/graph_realtime.py --duration 60 --cpu-latency off \
    --out "$R/graph_realtime_cpu_latency_off.json"
echo "== bench/graph_realtime.py --idle-spin off"
python bench/graph_realtime.py --duration 60 --idle-spin off \
    --out "$R/graph_realtime_idle_spin_off.json"
echo "== bench/graph_realtime.py --rt-priority 0"
python bench/graph_realtime.py --duration 60 --rt-priority 0 \
    --out "$R/graph_realtime_rt_priority_0.json"
echo "== bench/graph_realtime.py --load 2"
python bench/graph_realtime.py --duration 60 --load 2 --out "$R/graph_realtime_load_2.json"
echo "== bench/graph_realtime.py --robot panda"
python bench/graph_realtime.py --duration 60 --robot panda \
    --out "$R/graph_realtime_robot_panda.json"
echo "== bench/graph_realtime.py --layout processes --executor events"
python bench/graph_realtime.py --duration 60 --layout processes --executor events \
    --out "$R/graph_realtime_processes_events.json"
echo "== bench/recorder_stall.py"
python bench/recorder_stall.py
echo "== bench/message_costs.py"
python bench/message_costs.py
echo "== bench/tick_breakdown.py"
python bench/tick_breakdown.py
echo "== bench/campaign_throughput.py"
python bench/campaign_throughput.py
echo "== bench/campaign_throughput.py --plant mujoco"
python bench/campaign_throughput.py --plant mujoco
echo "== bench/benchmarks_md.py"
python bench/benchmarks_md.py
