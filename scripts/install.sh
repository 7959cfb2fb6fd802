#!/usr/bin/env bash
# Installs the project and everything its tests need. Safe to run again.
#
# Where: a virtual environment in .venv (made from the python3 on PATH, or from $BASE_PYTHON),
# so that nothing lands in whichever interpreter happens to come first on the PATH. Setting
# PYTHON (`make PYTHON=/usr/bin/python3.12 test`) installs into that interpreter instead.
#
# - Debian/Ubuntu as root: Mesa's EGL for headless rendering, and python3-venv if missing.
# - torch: the CPU build, before stable-baselines3 can pull a multi-GB CUDA one.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV_PYTHON=.venv/bin/python
PYTHON=${PYTHON:-$VENV_PYTHON}
BASE_PYTHON=${BASE_PYTHON:-python3}
as_root_with_apt() { [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; }

apt_packages=()
if ! ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa'; then
  apt_packages+=(libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0)
fi
if [ "$PYTHON" = "$VENV_PYTHON" ] && [ ! -x "$VENV_PYTHON" ] \
    && ! "$BASE_PYTHON" -c 'import venv, ensurepip' 2>/dev/null; then
  apt_packages+=(python3-venv python3-pip)
fi
if [ ${#apt_packages[@]} -gt 0 ]; then
  if as_root_with_apt; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${apt_packages[@]}" >/dev/null
  else
    echo "note: install ${apt_packages[*]} (apt) for headless rendering / a venv" >&2
  fi
fi

if [ "$PYTHON" = "$VENV_PYTHON" ]; then
  if [ ! -x "$VENV_PYTHON" ]; then
    echo "install: creating .venv from $(command -v "$BASE_PYTHON") ($("$BASE_PYTHON" -V 2>&1))"
    "$BASE_PYTHON" -m venv .venv
  fi
else
  echo "install: into $PYTHON ($(command -v "$PYTHON" || echo "$PYTHON")), as PYTHON asks"
fi

if ! "$PYTHON" -c "import torch" 2>/dev/null; then
  echo "install: torch (CPU build), then the project with its [dev] extra; about 1.5 GB of" \
       "wheels the first time"
  # PyTorch's CPU index first; where it cannot be reached (or a local wheel is configured),
  # the plain PyPI name.
  "$PYTHON" -m pip install -q "torch==2.13.0" --index-url https://download.pytorch.org/whl/cpu \
      --retries 0 --timeout 15 2>/dev/null || "$PYTHON" -m pip install -q "torch==2.13.0"
fi
"$PYTHON" -m pip install -q -e ".[dev]"
