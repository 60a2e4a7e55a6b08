#!/usr/bin/env bash
# soup3's two heads trained on for 1500 stage-2 steps, the plan kept (--heads-only), with the gate
# term at weight $2 (0.5: gate05; 0: gate00, the control): bash reports/gate_roc/train_heads.sh gate05 0.5
set -euo pipefail
D="runs/rebuild_r15/data/expert runs/rebuild_r15/data/dagger_12"
exec .venv/bin/ea-nav train --stage finetune --heads-only --init-from candidates/soup_r11_r15_r15b/model.safetensors \
  --data $D --out-dir runs/heads/${1:-gate05} --steps 1500 --batch-size 64 --lr-max 3e-4 --lr-min 3e-5 \
  --hindsight-prob 0.3 --label-stride 4 --exact-labels --threads 1 --seed 0 --log-every 50 --ckpt-every 250 \
  --distance-gate-weight ${2:-0.5} --resume
