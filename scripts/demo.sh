#!/usr/bin/env bash
# The demo: sets up .venv if needed, then runs the sim bridge and the ea_nav node together over
# ROS 2 in the gap world for a small and a large body. Writes out/demo/routes.png, the MCAP bags
# out/demo/run_small and out/demo/run_large, and out/demo/summary.json; prints SR / CR / SPL.
# Extra args go to ea-nav-demo (e.g. --seed 3, --max-seconds 40).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# DDS discovery stays on loopback; a domain of its own so parallel runs do not hear each other.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( ($$ % 40) + 60 ))}
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export PYTHONHASHSEED=0
rm -rf out/demo/run_small out/demo/run_large out/demo/seed_*
exec .venv/bin/ea-nav-demo --out out/demo "$@"
