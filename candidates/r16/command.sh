#!/usr/bin/env bash
# r16: soup3 + one DAgger round (13) through the look-around, rollouts weighted to the cells soup3 loses:
# the native Go2 at the overhang and the TurtleBot 4 (the demo's small body) in gap worlds
# Its expert data and validation episodes are r15's (hard links of runs/rebuild_r15/data/expert
# and val, made before it ran: 1000 episodes, seed 0, the same the step would write).
set -euo pipefail
exec .venv/bin/ea-nav rebuild --out-dir runs/rebuild_r16 --workers 2 --label-stride 4 --dagger-lr-max 5e-4 \
  --dagger-guard --dagger-correction --dagger-scan \
  --init-checkpoint candidates/soup_r11_r15_r15b/model.safetensors --first-round 13 \
  --dagger-rounds 13 --dagger-episodes 200 --dagger-steps 1500 --stage2-steps 1500 \
  --dagger-pairs overhang:go2 overhang:go2 overhang:go2 gap:turtlebot4 gap:turtlebot4 gap:turtlebot4 \
    gap:go2 overhang:turtlebot4 curb:scaled_robot curb:go2 indoor:go2 hard:turtlebot4 \
  --extra-data runs/rebuild_r15/data/dagger_12 runs/rebuild_r15/data/scan_views
