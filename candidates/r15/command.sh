#!/usr/bin/env bash
# r15: r11 + still views for the look-around (train.scan_views) + one DAgger round through it
set -euo pipefail
exec .venv/bin/ea-nav rebuild --out-dir runs/rebuild_r15 --workers 2 --label-stride 4 --dagger-lr-max 5e-4 \
  --dagger-guard --dagger-correction --dagger-scan \
  --init-checkpoint candidates/r11/model.safetensors --first-round 12 \
  --dagger-rounds 12 --dagger-episodes 200 --dagger-steps 1500 --stage2-steps 1500 \
  --dagger-kinds gap gap gap overhang curb indoor hard \
  --dagger-robots turtlebot4 turtlebot4 go2 go2 scaled_robot scaled_robot turtlebot3_burger \
  --scan-views 2000 --scan-view-headings 12 --scan-view-weight 2
