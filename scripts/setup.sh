#!/usr/bin/env bash
# Creates .venv (Python 3.11) with every pinned dependency and ea_nav itself (editable).
# Safe to run again: what is up to date is reused (stamps hold the inputs' hashes).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
req_stamp=.venv/.ea_nav_requirements.sha256
pkg_stamp=.venv/.ea_nav_package.sha256
want_req=$(cat requirements.txt requirements-ml.txt | sha256sum | cut -d' ' -f1)
want_pkg=$(cat setup.py setup.cfg | sha256sum | cut -d' ' -f1)
if [ ! -f "$req_stamp" ] || [ "$(cat "$req_stamp")" != "$want_req" ]; then
  echo "[setup] creating .venv and installing requirements.txt (about 2 minutes)"
  "$PY" -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q -r requirements.txt
  echo "$want_req" > "$req_stamp"
  rm -f "$pkg_stamp"
fi
if [ ! -f "$pkg_stamp" ] || [ "$(cat "$pkg_stamp")" != "$want_pkg" ]; then
  echo "[setup] installing ea_nav (editable)"
  log=.venv/ea_nav_install.log
  if ! .venv/bin/python -m pip install -q --no-deps -e . >"$log" 2>&1; then
    cat "$log" >&2
    exit 1
  fi
  echo "$want_pkg" > "$pkg_stamp"
fi
# The ROS interface packages PyPI lacks (tf2_msgs, nav2_msgs' NavigateToPose), generated and
# compiled into .venv with the build-only wheels of requirements-build.txt (about 25 s once;
# skipped while up to date, and where a ROS install on AMENT_PREFIX_PATH provides them).
build_stamp=.venv/.ea_nav_build_requirements.sha256
want_build=$(sha256sum requirements-build.txt | cut -d' ' -f1)
if [ ! -f "$build_stamp" ] || [ "$(cat "$build_stamp")" != "$want_build" ]; then
  echo "[setup] installing requirements-build.txt (interface build tools)"
  .venv/bin/python -m pip install -q -r requirements-build.txt
  echo "$want_build" > "$build_stamp"
fi
.venv/bin/python scripts/build_interfaces.py
touch .venv/COLCON_IGNORE  # colcon builds of this checkout must not crawl the wheels' share/
# Byte-compile the package once: the node tests start the node as a fresh process, and on a
# fresh clone its first start otherwise compiles every module inside their liveness waits.
.venv/bin/python -m compileall -q ea_nav_core ea_nav_ros msg_adapters >/dev/null
