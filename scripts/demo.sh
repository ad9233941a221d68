#!/usr/bin/env bash
# The main job on a fresh machine: set up .venv (bpy, OpenImageIO, numpy, pytest), then bake the sample torch
# scene's LDRM lights and render it to out/torch.png. Extra arguments go to scripts/render_sample.py.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$here/scripts/bootstrap.sh"
exec "${LDRM_VENV:-$here/.venv}/bin/python" "$here/scripts/render_sample.py" "$@"
