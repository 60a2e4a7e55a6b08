#!/usr/bin/env bash
# soup3's full evaluation, the one that made reports/ when it replaced r11 (2026-12-25, 3807 s
# on the two cores; model card, "The shipped checkpoint"), paired with r11's (reports/r11/).
# Rounds 7-11's data are no longer on the development machine; their worlds are disjoint from
# the evaluation's seeds (0 skipped in r11's run), so only the data still there is listed for
# exclusion.
set -euo pipefail
E=.venv/bin/ea-nav
C=candidates/soup_r11_r15_r15b/model.safetensors
OUT=${1:-runs/eval_soup3_ship}
export OMP_WAIT_POLICY=PASSIVE PYTHONHASHSEED=0
TRAIN=()
for d in runs/rebuild_r15/data/expert runs/rebuild_r15/data/scan_views runs/rebuild_r15/data/dagger_12; do
  [ -d "$d" ] && TRAIN+=("$d")
done
$E eval --out "$OUT" --checkpoint "$C" --train-data "${TRAIN[@]}" \
  --robot turtlebot4 go2 --episodes 40 --embodiment-episodes 40 --workers 2 --threads 1 \
  --experiments perception correction navigation embodiment \
  --nav-methods ours_scan ours_corr ours_noguard ours_stoponly ours_nocorr reactive expert \
  --embodiment-methods ours_scan ours_corr expert
$E compare "$OUT" reports/r11 --method ours_scan --out "$OUT/vs_r11.md"
$E route-view "$OUT/table5_embodiment_episodes.csv" --out "$OUT/table5_route_view.md"
