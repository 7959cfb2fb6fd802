#!/usr/bin/env bash
# Installs the project and everything its tests need. Safe to run again.
#
# - Debian/Ubuntu as root: Mesa's EGL for headless rendering (MUJOCO_GL=egl).
# - A system Python that pip may not touch (PEP 668, e.g. Debian's /usr/bin/python3): a
#   virtual environment in .venv, which the Makefile then uses.
# - torch: the CPU build, before stable-baselines3 can pull a multi-GB CUDA one.
set -euo pipefail
cd "$(dirname "$0")/.."
PYTHON=${PYTHON:-python3}
as_root_with_apt() { [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; }

apt_packages=()
if ! ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa'; then
  apt_packages+=(libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0)
fi
externally_managed=$("$PYTHON" -c 'import os, sysconfig; print(int(os.path.exists(
    os.path.join(sysconfig.get_path("stdlib"), "EXTERNALLY-MANAGED"))))')
if [ "$externally_managed" = 1 ] && ! "$PYTHON" -c 'import venv, ensurepip' 2>/dev/null; then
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

if [ "$externally_managed" = 1 ]; then
  [ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
  PYTHON=.venv/bin/python
fi

if ! "$PYTHON" -c "import torch" 2>/dev/null; then
  # PyTorch's CPU index first; where it cannot be reached (or a local wheel is configured),
  # the plain PyPI name.
  "$PYTHON" -m pip install -q "torch==2.13.0" --index-url https://download.pytorch.org/whl/cpu \
      --retries 0 --timeout 15 2>/dev/null || "$PYTHON" -m pip install -q "torch==2.13.0"
fi
"$PYTHON" -m pip install -q -e ".[dev]"
