"""Validate the extension with Blender's own validator and build build/ldrm.zip with its builder.

    .venv/blender-5.2/bin/python scripts/build_extension.py

Install the zip in Blender with Edit > Preferences > Get Extensions > (menu) Install from Disk.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from blender_env import BUILD, ROOT  # noqa: E402

import bl_pkg  # noqa: E402

if __name__ == "__main__":
    os.makedirs(BUILD, exist_ok=True)
    out = os.path.join(BUILD, "ldrm.zip")
    if bl_pkg.cli_extension(["validate", ROOT]) != 0:
        sys.exit(1)
    sys.exit(bl_pkg.cli_extension(["build", "--source-dir", ROOT, "--output-filepath", out]))
