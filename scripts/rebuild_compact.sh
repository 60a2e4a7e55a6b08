#!/usr/bin/env bash
# A compact recipe for the tiny preset from nothing, made to fit about two hours on two CPU
# cores (the shipped chain, scripts/rebuild_shipped.sh, takes 8-9 hours): two `ea-nav rebuild`
# runs, the second continuing the first, then the held-out evaluation of reports/.
#
#   bash scripts/rebuild_compact.sh [OUT]        # OUT defaults to runs/compact
#
# a: expert data, stage 1, DAgger rounds 1-2 driving the action branch alone, stage 2 (so that
#    the Spatial Perception head the next rounds' correction gate reads is trained), tau.
# b: rounds 3-4 from a's model through the node's controller (depth guard, correction gate,
#    look-around) with r11's world and body mix, every round so far aggregated; stage 2 on
#    exact labels of every 4th frame; tau.
# Every step resumes: run it again after an interruption and it goes on from what is on disk.
# b's expert and validation episodes are a's (same seeds), hard-linked rather than made twice.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
OUT=${1:-runs/compact}
export OMP_WAIT_POLICY=PASSIVE
# torch threads while training: 2 when nothing else runs on the two cores, 1 when it shares them
THREADS=${THREADS:-2}
ea() { .venv/bin/ea-nav "$@"; }

ea rebuild --out-dir "$OUT/a" --workers 2 --threads "$THREADS" \
  --dagger-rounds 2 --dagger-episodes 200 --dagger-steps 800 --stage2-steps 800 \
  --dagger-kinds indoor indoor gap overhang curb hard gap overhang

mkdir -p "$OUT/b/data"
for d in expert val; do
  [ -e "$OUT/b/data/$d" ] || cp -al "$OUT/a/data/$d" "$OUT/b/data/$d"
done
ea rebuild --out-dir "$OUT/b" --workers 2 --threads "$THREADS" \
  --label-stride 4 --dagger-lr-max 5e-4 --dagger-guard --dagger-correction --dagger-scan \
  --init-checkpoint "$OUT/a/model.safetensors" --first-round 3 \
  --dagger-rounds 4 --dagger-episodes 150 --dagger-steps 1000 --stage2-steps 1500 \
  --dagger-kinds gap gap gap overhang curb indoor hard \
  --dagger-robots turtlebot4 turtlebot4 go2 go2 scaled_robot scaled_robot turtlebot3_burger \
  --extra-data "$OUT/a/data/dagger_1" "$OUT/a/data/dagger_2"
# held-out evaluation as in reports/ (Tables 2-5; ours_scan is what the node runs)
if [ ! -f "$OUT/eval/summary.json" ]; then
  ea eval --out "$OUT/eval" --checkpoint "$OUT/b/model.safetensors" \
    --train-data "$OUT/b/data/expert" "$OUT/a/data/dagger_1" "$OUT/a/data/dagger_2" \
    "$OUT/b/data/dagger_3" "$OUT/b/data/dagger_4" \
    --robot turtlebot4 go2 --episodes 40 --embodiment-episodes 40 --workers 2 --threads 1 \
    --experiments perception correction navigation embodiment \
    --nav-methods ours_scan ours_corr ours_noguard ours_stoponly ours_nocorr reactive expert \
    --embodiment-methods ours_scan ours_corr expert
fi
echo "rebuilt: $OUT/b/model.safetensors; evaluation: $OUT/eval"
ea compare "$OUT/eval" reports --method ours_scan --out "$OUT/eval/vs_shipped_reports.md" > /dev/null
echo "paired with the shipped figures: $OUT/eval/vs_shipped_reports.md"
