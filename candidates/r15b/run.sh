#!/usr/bin/env bash
# r15b: the views-only ablation of r15: r11 + BC on the expert data and the still views, no new round
set -euo pipefail
E=.venv/bin/ea-nav
D="runs/rebuild_r15/data/expert runs/rebuild_r15/data/scan_views"
COMMON="--preset tiny --depth-grid 0 --max-depth-m 0 --action-dim-weights 1 1 12 --batch-size 64 --hindsight-prob 0.3 --seed 0 --threads 1 --log-every 50 --ckpt-every 250 --resume"
[ -f runs/r15b/bc/model.safetensors ] || $E train --stage pretrain --out-dir runs/r15b/bc --data $D $COMMON \
  --init-from candidates/r11/model.safetensors --steps 1500 --lr-max 5e-4 --lr-min 5e-5
[ -f runs/r15b/stage2/model.safetensors ] || $E train --stage finetune --out-dir runs/r15b/stage2 --data $D $COMMON \
  --init-from runs/r15b/bc/model.safetensors --steps 1500 --exact-labels --label-stride 4
.venv/bin/python - <<'PY'
import shutil
from pathlib import Path
from ea_nav_core.train.rebuild import RebuildConfig, _episodes
from ea_nav_core.evaluate.calibrate import calibrate_checkpoint
cfg = RebuildConfig(out_dir='runs/r15b', workers=1)
val = Path('runs/r15b/data/val')
_episodes(cfg, val, cfg.val_episodes, 200 + cfg.seed, 0.0)
final = Path('runs/r15b/model.safetensors')
tmp = Path('runs/r15b/model.tmp.safetensors')
shutil.copyfile('runs/r15b/stage2/model.safetensors', tmp)
sweep = calibrate_checkpoint(str(tmp), [str(val)], None,
    exclude_data=['runs/rebuild_r15/data/expert', 'runs/rebuild_r15/data/scan_views'],
    report='runs/r15b/calibration.md')
tmp.rename(final)
print('tau', sweep.tau, sweep.criterion)
PY
