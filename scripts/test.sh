#!/usr/bin/env bash
# Set up .venv if needed and run the whole test suite (engine tests, then Blender tests with the real bpy
# module). Extra arguments go to pytest.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$here/scripts/bootstrap.sh"
cd "$here"
exec "${LDRM_VENV:-$here/.venv}/bin/python" -m pytest tests "$@"
