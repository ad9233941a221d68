"""Start the bpy module with the ldrm extension built by Blender's builder and installed from that zip, into a
private BLENDER_USER_RESOURCES (build/blender-user), the way a user's Blender would have it.

Import this module before anything else imports bpy: ``from blender_env import bpy``.
"""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.path.join(ROOT, "build")
os.environ.setdefault("BLENDER_USER_RESOURCES", os.path.join(BUILD, "blender-user"))
os.environ.setdefault("XDG_CACHE_HOME", os.path.join(BUILD, "cache"))

import bpy  # noqa: E402

MODULE = "bl_ext.user_default.ldrm"


def install_extension() -> None:
    """Build the extension with Blender's extension builder into a private temporary folder, then install and
    enable it from that zip. Private, because several processes do this at once (the test suite runs every
    Blender line side by side, and tests start these scripts): Blender's builder writes ``.NAME.zip`` and renames
    it, so a shared path let one process rename another's file away."""
    import shutil
    import tempfile

    import addon_utils
    import bl_pkg

    if bl_pkg.cli_extension(["validate", ROOT]) != 0:
        sys.exit("blender_manifest.toml does not validate")
    work = tempfile.mkdtemp(prefix="ldrm-build-")
    try:
        zip_path = os.path.join(work, "ldrm.zip")
        if bl_pkg.cli_extension(["build", "--source-dir", ROOT, "--output-filepath", zip_path]) != 0:
            sys.exit("building the extension failed")
        bpy.ops.wm.read_homefile(use_empty=True)
        if bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                    enable_on_install=True) != {"FINISHED"}:
            sys.exit("installing the extension failed")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    addon_utils.enable(MODULE, default_set=True)


def exit_process(code: int = 0) -> None:
    """Leave a script that used bpy with ``code`` (the installed extension's ``compat.exit_process``): the bpy
    4.x module can crash in its exit handlers after good work, which would turn a success into exit 245."""
    import importlib

    importlib.import_module(MODULE + ".compat").exit_process(int(code or 0))
