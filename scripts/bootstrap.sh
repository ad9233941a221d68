#!/usr/bin/env bash
# Sets up the virtualenv of one supported Blender line with everything ldrm's tests, demo and command line need:
# that line's bpy module (Blender as a Python module), the PyPI OpenImageIO of the minor that Blender bundles
# (the bpy wheel does not expose its own copy), the numpy the wheel pins, and pytest.
#
#   bash scripts/bootstrap.sh [--print-python]
#
# The line: LDRM_BLENDER=4.5|5.2|5.3; unset, 5.2 LTS where a Python 3.13 is found, else 4.5 LTS where only a
# Python 3.11 is found. The venv is .venv/blender-<line> (LDRM_VENV overrides it). Safe to re-run: it installs
# only when the line's requirements file changed. --print-python prints the venv's python on stdout (all else
# goes to stderr). PYTHON=/path/to/python picks the interpreter.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
source "$here/scripts/lines.sh"

line="$(ldrm_pick_line)" || exit 1
py="$(ldrm_find_python "$(ldrm_line_python "$line")")" || {
  echo "bootstrap: Blender $line needs Python $(ldrm_line_python "$line"), which was not found; install it (e.g. pyenv install $(ldrm_line_python "$line")) or set PYTHON=/path/to/python$(ldrm_line_python "$line")" >&2
  exit 1
}
venv="${LDRM_VENV:-$here/.venv/blender-$line}"
req="$here/requirements/blender-$line.txt"
if [ ! -x "$venv/bin/python" ]; then
  echo "bootstrap: creating $venv (Blender $line, $("$py" -V 2>&1))" >&2
  mkdir -p "$(dirname "$venv")"
  "$py" -m venv "$venv"
fi
stamp="$venv/.ldrm-requirements"
if ! cmp -s "$req" "$stamp" 2>/dev/null; then
  echo "bootstrap: installing $(basename "$req") into $venv (the bpy wheel is about 400 MB)" >&2
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --upgrade pip >&2
  # Not --no-compile: it saved 16 of 38 s here, but Blender never writes .pyc files (sys.dont_write_bytecode), so
  # every bpy process then compiled its startup scripts again (no .pyc in bpy/ after a run; the suite took 676 s
  # against 611 s, one run each).
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$req" >&2
  cp "$req" "$stamp"
fi
if [ "${1:-}" = "--print-python" ]; then
  echo "$venv/bin/python"
fi
