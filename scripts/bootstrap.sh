#!/usr/bin/env bash
# Creates .venv with everything ldrm's tests, demo and command line need: the bpy module (Blender as a Python
# module), OpenImageIO (the PyPI bpy does not expose Blender's bundled copy), numpy (pinned by bpy) and pytest.
# Safe to re-run: it only installs what is missing.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${LDRM_VENV:-$here/.venv}"
py="${PYTHON:-python3.11}"
command -v "$py" >/dev/null 2>&1 || py=python3
if ! "$py" -c 'import sys; sys.exit(0 if sys.version_info[:2] == (3, 11) else 1)'; then
  echo "bootstrap: bpy 5.0.1 needs Python 3.11; set PYTHON=/path/to/python3.11" >&2
  exit 1
fi
if [ ! -x "$venv/bin/python" ]; then
  "$py" -m venv "$venv"
fi
stamp="$venv/.ldrm-requirements"
if ! cmp -s "$here/requirements-dev.txt" "$stamp" 2>/dev/null; then
  "$venv/bin/python" -m pip install --quiet --upgrade pip
  "$venv/bin/python" -m pip install --quiet -r "$here/requirements-dev.txt"
  cp "$here/requirements-dev.txt" "$stamp"
fi
