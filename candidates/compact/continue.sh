#!/usr/bin/env bash
# Two more DAgger rounds of the compact recipe's run-b kind from an earlier run's model, then
# the evaluation of ours_scan on reports/' worlds. Run from anywhere; paths under runs/compact.
#
#   bash candidates/compact/continue.sh c b 5   # c = b + rounds 5-6, Tables 4-5 (as run)
#   EXPERIMENTS=embodiment bash candidates/compact/continue.sh d c 7   # d = c + rounds 7-8
set -euo pipefail
cd "$(dirname "$0")/../.."  # the repository root
NEW=$1 PREV=$2 FIRST=$3
LAST=$((FIRST + 1))
OUT=runs/compact
EXPERIMENTS=${EXPERIMENTS:-navigation embodiment}
export OMP_WAIT_POLICY=PASSIVE PYTHONHASHSEED=0
ea() { .venv/bin/ea-nav "$@"; }
# every earlier round's folder: rounds 1-2 are run a's, the later ones two to a run
rounds=()
for d in "$OUT"/{a,b,c,d,e,f,g}/data/dagger_*; do
  [ -d "$d" ] || continue
  n=${d##*_}
  [ "$n" -lt "$FIRST" ] && rounds+=("$d")
done
mkdir -p "$OUT/$NEW/data"
for d in expert val; do
  [ -e "$OUT/$NEW/data/$d" ] || cp -al "$OUT/$PREV/data/$d" "$OUT/$NEW/data/$d"
done
ea rebuild --out-dir "$OUT/$NEW" --workers 2 --threads "${THREADS:-2}" \
  --label-stride 4 --dagger-lr-max 5e-4 --dagger-guard --dagger-correction --dagger-scan \
  --init-checkpoint "$OUT/$PREV/model.safetensors" --first-round "$FIRST" \
  --dagger-rounds "$LAST" --dagger-episodes 150 --dagger-steps 1000 --stage2-steps 1500 \
  --dagger-kinds gap gap gap overhang curb indoor hard \
  --dagger-robots turtlebot4 turtlebot4 go2 go2 scaled_robot scaled_robot turtlebot3_burger \
  --extra-data "${rounds[@]}"
if [ ! -f "runs/eval_compact_$NEW/summary.json" ]; then
  # shellcheck disable=SC2086  # EXPERIMENTS is a word list
  ea eval --out "runs/eval_compact_$NEW" --checkpoint "$OUT/$NEW/model.safetensors" \
    --train-data "$OUT/$NEW/data/expert" "${rounds[@]}" \
    "$OUT/$NEW/data/dagger_$FIRST" "$OUT/$NEW/data/dagger_$LAST" \
    --robot turtlebot4 go2 --episodes 40 --embodiment-episodes 40 --workers 2 --threads 1 \
    --experiments $EXPERIMENTS --nav-methods ours_scan --embodiment-methods ours_scan
fi
echo "rebuilt: $OUT/$NEW/model.safetensors; evaluation: runs/eval_compact_$NEW"
