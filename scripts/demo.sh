#!/usr/bin/env bash
# The main job on a fresh machine: set up the virtualenv of a Blender line (bpy, OpenImageIO, numpy, pytest;
# 5.2 LTS by default, LDRM_BLENDER=4.5|5.2|5.3 to choose), then bake the sample torch scene's LDRM lights and
# render it to out/torch.png. Extra arguments go to scripts/render_sample.py.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="$(bash "$here/scripts/bootstrap.sh" --print-python)"
exec "$py" "$here/scripts/render_sample.py" "$@"
