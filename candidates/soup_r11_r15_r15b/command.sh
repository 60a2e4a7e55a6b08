#!/usr/bin/env bash
# The shipped checkpoint since 2026-12-25: the uniform mean of r11, r15 and r15b (both r11
# trained on with still views for the look-around). Rebuilds model.safetensors bit for bit
# (sha256 07e88d8ab08f9223...); r11's normalisation and tau 0.7 (the first input's).
set -euo pipefail
.venv/bin/ea-nav average candidates/r11/model.safetensors candidates/r15/model.safetensors \
  candidates/r15b/model.safetensors --out "${1:-candidates/soup_r11_r15_r15b/model.safetensors}"
