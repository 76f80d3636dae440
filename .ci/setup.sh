#!/usr/bin/env bash
# Set-up of a fresh clone: called by `make setup` (never needs to be run by hand).
#   .ci/setup.sh VENV TORCH_SPEC
set -euo pipefail
venv=${1:-.venv}
torch_spec=${2:-torch==2.13.0}
py=${PYTHON:-python3}

"$py" -c 'import sys; assert sys.version_info >= (3, 10), sys.version' \
  || { echo "setup: Python >= 3.10 is needed (found $("$py" --version 2>&1))" >&2; exit 1; }
[ -x "$venv/bin/python" ] || "$py" -m venv "$venv"
pip=("$venv/bin/python" -m pip install --disable-pip-version-check -q)

# 1. torch first, with an exact pin: with no torch installed, an unpinned `torch` would pull a
#    multi-GB CUDA build; 2.13.0 resolves to the CPU wheel on this machine.
# shellcheck disable=SC2086
"${pip[@]}" $torch_spec
# 2. the package and its dev extras (editable, so notebooks see the working tree).
"${pip[@]}" -e '.[dev]'
# 3. pyrender 0.1.45 pins PyOpenGL 3.1.0, which cannot create an OSMesa context
#    ("cannot import OSMesaCreateContextAttribs"); 3.1.10 can, and pyrender works with it.
#    pip reports the pin as a conflict: expected, harmless.
"${pip[@]}" PyOpenGL==3.1.10 2>&1 | grep -v "pyrender 0.1.45 requires PyOpenGL==3.1.0" | grep -v "dependency resolver" || true
# 4. Offscreen GL for the renders: Debian's OSMesa.
if ! ldconfig -p 2>/dev/null | grep -q 'libOSMesa\.so'; then
  if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    echo "setup: installing Debian's libosmesa6 (offscreen OpenGL)"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libosmesa6 >/dev/null
  elif command -v apt-get >/dev/null; then
    echo "setup: offscreen rendering needs OSMesa: run 'sudo apt-get install libosmesa6'" >&2
  else
    echo "setup: offscreen rendering needs OSMesa (Debian/Ubuntu: libosmesa6; conda: mesalib);" \
         "render tests will be skipped until it is installed" >&2
  fi
fi
"$venv/bin/python" -c 'import torch, igl, pyrender, OpenGL; print(f"setup: torch {torch.__version__}, PyOpenGL {OpenGL.__version__}, ok")'
