#!/usr/bin/env bash
# Rebuilds the shipped checkpoint (ea_nav_core/checkpoints/ea_nav_tiny.safetensors, "soup3") from
# nothing: the eight `ea-nav rebuild` runs that made r11 (each starting from the one before),
# r15 and r15b (r11 trained on with still views for the look-around), the mean of r11, r15 and
# r15b's weights (`ea-nav average`, model card, "The shipped checkpoint"), then its held-out
# evaluation.
#
#   bash scripts/rebuild_shipped.sh [OUT]        # OUT defaults to runs/shipped
#
# Every step resumes: run it again after an interruption and it goes on from what is on disk.
# Stage 2's labels are cached per data folder (ea_nav_core/data/label_cache.py): each run
# labels only its own expert data and the round it adds; the earlier rounds' folders, listed at
# the same places, keep the labels the first run that listed them made.
# Wall time on two CPU cores: about 10 hours in all (r4 about 90 min, each later round
# 45-110 min, r15 about 55 min, r15b about 40 min, the evaluation about 60-80 min). Seeded
# throughout, but not bit-identical with the shipped file: rounds 5-11 drove through the depth
# guard as it was on their day (the model card says which), and float sums differ between CPUs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
OUT=${1:-runs/shipped}
export OMP_WAIT_POLICY=PASSIVE
ea() { .venv/bin/ea-nav "$@"; }
common=(--workers 2 --label-stride 4 --dagger-lr-max 5e-4 --dagger-guard --dagger-correction)

# r4: expert data, stage 1, DAgger rounds 1-4, stage 2, calibration (shipped 2026-12-15 to 12-23)
ea rebuild --out-dir "$OUT/r4" --workers 1 --dagger-rounds 4 --dagger-episodes 250 \
  --dagger-kinds indoor indoor gap overhang curb hard gap overhang \
  --stage2-steps 3000 --label-stride 4

# r5g: round 5 from r4, driving through the depth guard and the correction gate
ea rebuild --out-dir "$OUT/r5g" "${common[@]}" \
  --init-checkpoint "$OUT/r4/model.safetensors" --first-round 5 \
  --dagger-rounds 5 --dagger-episodes 300 --dagger-steps 2000 --stage2-steps 3000 \
  --dagger-kinds indoor indoor gap gap overhang overhang curb hard \
  --dagger-robots scaled_robot scaled_robot scaled_robot turtlebot4 turtlebot4 go2 go2 go2 \
  turtlebot3_burger

# r6: round 6 from r5g's round-5 behaviour-cloning checkpoint, round 5's data kept
ea rebuild --out-dir "$OUT/r6" "${common[@]}" \
  --init-checkpoint "$OUT/r5g/dagger_5/model.safetensors" --first-round 6 \
  --dagger-rounds 6 --dagger-episodes 300 --dagger-steps 2000 --stage2-steps 3000 \
  --dagger-kinds indoor indoor gap gap overhang overhang curb hard \
  --dagger-robots scaled_robot scaled_robot scaled_robot turtlebot4 turtlebot4 go2 go2 go2 \
  turtlebot3_burger \
  --extra-data "$OUT/r5g/data/dagger_5"

# r7: round 7 from r6, more small bodies (r5g's and r6's round data were not kept then)
ea rebuild --out-dir "$OUT/r7" "${common[@]}" \
  --init-checkpoint "$OUT/r6/model.safetensors" --first-round 7 \
  --dagger-rounds 7 --dagger-episodes 240 --dagger-steps 2000 --stage2-steps 2000 \
  --dagger-kinds indoor indoor gap gap overhang overhang curb curb hard \
  --dagger-robots turtlebot4 turtlebot4 go2 go2 scaled_robot scaled_robot turtlebot3_burger

# r8 (shipped 2026-12-23 to 12-24): round 8 from r7, gap worlds and large bodies, rounds 7 and 8 together
ea rebuild --out-dir "$OUT/r8" "${common[@]}" \
  --init-checkpoint "$OUT/r7/model.safetensors" --first-round 8 \
  --dagger-rounds 8 --dagger-episodes 200 --dagger-steps 1500 --stage2-steps 1500 \
  --dagger-kinds gap gap gap overhang curb indoor hard \
  --dagger-robots scaled_robot scaled_robot scaled_robot turtlebot4 go2 turtlebot3_burger \
  --extra-data "$OUT/r7/data/dagger_7"

# r9: round 9 from r8, rounds 7-9 together
ea rebuild --out-dir "$OUT/r9" "${common[@]}" \
  --init-checkpoint "$OUT/r8/model.safetensors" --first-round 9 \
  --dagger-rounds 9 --dagger-episodes 200 --dagger-steps 1500 --stage2-steps 1500 \
  --dagger-kinds gap gap overhang overhang curb curb indoor hard \
  --dagger-robots scaled_robot scaled_robot turtlebot4 turtlebot4 go2 go2 turtlebot3_burger \
  --extra-data "$OUT/r7/data/dagger_7" "$OUT/r8/data/dagger_8"

# r10 (shipped 2026-12-24): round 10 from r9, r8's mix, rounds 7-10 together
ea rebuild --out-dir "$OUT/r10" "${common[@]}" \
  --init-checkpoint "$OUT/r9/model.safetensors" --first-round 10 \
  --dagger-rounds 10 --dagger-episodes 200 --dagger-steps 1500 --stage2-steps 1500 \
  --dagger-kinds gap gap gap overhang curb indoor hard \
  --dagger-robots scaled_robot scaled_robot scaled_robot turtlebot4 go2 turtlebot3_burger \
  --extra-data "$OUT/r7/data/dagger_7" "$OUT/r8/data/dagger_8" "$OUT/r9/data/dagger_9"

# r11 (shipped 2026-12-24 to 12-25): round 11 from r10, native bodies in gap worlds, rollouts
# starting with the look-around, rounds 7-11 together
ea rebuild --out-dir "$OUT/r11" "${common[@]}" --dagger-scan \
  --init-checkpoint "$OUT/r10/model.safetensors" --first-round 11 \
  --dagger-rounds 11 --dagger-episodes 200 --dagger-steps 1500 --stage2-steps 1500 \
  --dagger-kinds gap gap gap overhang curb indoor hard \
  --dagger-robots turtlebot4 turtlebot4 go2 go2 scaled_robot scaled_robot turtlebot3_burger \
  --extra-data "$OUT/r7/data/dagger_7" "$OUT/r8/data/dagger_8" "$OUT/r9/data/dagger_9" \
  "$OUT/r10/data/dagger_10"
# r15: r11 trained on with 24 000 still views of world starts for the look-around (2000 worlds x
# 12 headings, labelled by the expert, weight 2) and a twelfth round through the look-around
ea rebuild --out-dir "$OUT/r15" "${common[@]}" --dagger-scan \
  --init-checkpoint "$OUT/r11/model.safetensors" --first-round 12 \
  --dagger-rounds 12 --dagger-episodes 200 --dagger-steps 1500 --stage2-steps 1500 \
  --dagger-kinds gap gap gap overhang curb indoor hard \
  --dagger-robots turtlebot4 turtlebot4 go2 go2 scaled_robot scaled_robot turtlebot3_burger \
  --scan-views 2000 --scan-view-headings 12 --scan-view-weight 2
# r15b: the views alone: behaviour cloning and stage 2 from r11 on r15's expert data and views
train_common=(--preset tiny --depth-grid 0 --max-depth-m 0 --action-dim-weights 1 1 12
  --batch-size 64 --hindsight-prob 0.3 --seed 0 --threads 1 --log-every 50 --ckpt-every 250
  --resume)
ea train --stage pretrain --out-dir "$OUT/r15b/bc" \
  --data "$OUT/r15/data/expert" "$OUT/r15/data/scan_views" \
  --init-from "$OUT/r11/model.safetensors" --steps 1500 --lr-max 5e-4 --lr-min 5e-5 \
  "${train_common[@]}"
ea train --stage finetune --out-dir "$OUT/r15b/stage2" \
  --data "$OUT/r15/data/expert" "$OUT/r15/data/scan_views" \
  --init-from "$OUT/r15b/bc/model.safetensors" --steps 1500 --exact-labels --label-stride 4 \
  "${train_common[@]}"
# the shipped file (since 2026-12-25): the uniform mean of r11, r15 and r15b, r11's tau 0.7
ea average "$OUT/r11/model.safetensors" "$OUT/r15/model.safetensors" \
  "$OUT/r15b/stage2/model.safetensors" --out "$OUT/soup3/model.safetensors"
# held-out evaluation as in reports/ (Tables 2-5; ours_scan is what the node runs)
if [ ! -f "$OUT/eval/summary.json" ]; then
  ea eval --out "$OUT/eval" --checkpoint "$OUT/soup3/model.safetensors" \
    --train-data "$OUT/r11/data/expert" "$OUT/r7/data/dagger_7" "$OUT/r8/data/dagger_8" \
    "$OUT/r9/data/dagger_9" "$OUT/r10/data/dagger_10" "$OUT/r11/data/dagger_11" \
    "$OUT/r15/data/expert" "$OUT/r15/data/scan_views" "$OUT/r15/data/dagger_12" \
    --robot turtlebot4 go2 --episodes 40 --embodiment-episodes 40 --workers 2 --threads 1 \
    --experiments perception correction navigation embodiment \
    --nav-methods ours_scan ours_corr ours_noguard ours_stoponly ours_nocorr reactive expert \
    --embodiment-methods ours_scan ours_corr expert
fi
echo "rebuilt: $OUT/soup3/model.safetensors; evaluation: $OUT/eval"
ea compare "$OUT/eval" reports --method ours_scan --out "$OUT/eval/vs_shipped_reports.md" > /dev/null
echo "paired with the shipped figures: $OUT/eval/vs_shipped_reports.md"
