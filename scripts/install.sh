#!/usr/bin/env bash
# Installs the project and everything its tests need. Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}

# Offscreen rendering (MUJOCO_GL=egl) needs Mesa's EGL; install it where we can (root, Debian).
if ! ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa'; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
      libegl1 libegl-mesa0 libgl1-mesa-dri >/dev/null
  else
    echo "note: install libegl1 libegl-mesa0 libgl1-mesa-dri for headless rendering" >&2
  fi
fi

# Torch first, pinned: stable-baselines3 would otherwise pull a multi-GB CUDA build.
if ! "$PYTHON" -c "import torch" 2>/dev/null; then
  "$PYTHON" -m pip install -q "torch==2.13.0"
fi
"$PYTHON" -m pip install -q -e ".[dev]"
