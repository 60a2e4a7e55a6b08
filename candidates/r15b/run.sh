#!/usr/bin/env bash
# r15b: the views-only ablation of r15: r11 + BC on the expert data and the still views, no new round.
# The same recipe on other data (candidates/r17/run.sh): OUT, DATA (episode dirs, space-separated)
# and THREADS from the environment; unset, they are r15b's.
set -euo pipefail
E=.venv/bin/ea-nav
OUT=${OUT:-runs/r15b}
D=${DATA:-runs/rebuild_r15/data/expert runs/rebuild_r15/data/scan_views}
COMMON="--preset tiny --depth-grid 0 --max-depth-m 0 --action-dim-weights 1 1 12 --batch-size 64 --hindsight-prob 0.3 --seed 0 --threads ${THREADS:-1} --log-every 50 --ckpt-every 250 --resume"
[ -f $OUT/bc/model.safetensors ] || $E train --stage pretrain --out-dir $OUT/bc --data $D $COMMON \
  --init-from candidates/r11/model.safetensors --steps 1500 --lr-max 5e-4 --lr-min 5e-5
[ -f $OUT/stage2/model.safetensors ] || $E train --stage finetune --out-dir $OUT/stage2 --data $D $COMMON \
  --init-from $OUT/bc/model.safetensors --steps 1500 --exact-labels --label-stride 4
OUT=$OUT D=$D .venv/bin/python - <<'PY'
import os
import shutil
from pathlib import Path
from ea_nav_core.train.rebuild import RebuildConfig, _episodes
from ea_nav_core.evaluate.calibrate import calibrate_checkpoint
out = Path(os.environ['OUT'])
cfg = RebuildConfig(out_dir=str(out), workers=1)
val = out / 'data' / 'val'
_episodes(cfg, val, cfg.val_episodes, 200 + cfg.seed, 0.0)
final = out / 'model.safetensors'
tmp = out / 'model.tmp.safetensors'
shutil.copyfile(out / 'stage2' / 'model.safetensors', tmp)
sweep = calibrate_checkpoint(str(tmp), [str(val)], None, exclude_data=os.environ['D'].split(),
    report=str(out / 'calibration.md'))
tmp.rename(final)
print('tau', sweep.tau, sweep.criterion)
PY
