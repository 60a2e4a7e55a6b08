#!/usr/bin/env bash
# r17: r11 + BC on the expert data, the still views, round 12 (r11's rollouts, r15) and round 13
# (soup3's rollouts, r16): a fourth soup ingredient trained from r11 on data r11 never saw.
# r15b's recipe (candidates/r15b/run.sh) on that data, two torch threads. Needs
# runs/rebuild_r15/data (candidates/r15/command.sh) and runs/rebuild_r16/data/dagger_13
# (candidates/r16/command.sh) first.
set -euo pipefail
exec env OUT=runs/r17 THREADS=2 DATA="runs/rebuild_r15/data/expert runs/rebuild_r15/data/scan_views runs/rebuild_r15/data/dagger_12 runs/rebuild_r16/data/dagger_13" \
  bash candidates/r15b/run.sh
