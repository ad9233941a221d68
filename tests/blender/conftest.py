"""Blender tests: the real bpy module, with the extension built by Blender's own builder and installed from
that zip into a temporary BLENDER_USER_RESOURCES, as a user would. Every test starts from an empty file."""

import os
import shutil
import sys
import tempfile

import pytest

# Must happen before bpy is imported anywhere in this process.
_RESOURCES = tempfile.mkdtemp(prefix="ldrm-user-resources-")
os.environ["BLENDER_USER_RESOURCES"] = _RESOURCES
os.environ["XDG_CACHE_HOME"] = os.path.join(_RESOURCES, "cache")  # EEVEE's shader cache stays out of ~

bpy = pytest.importorskip("bpy")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import blender_helpers as bh  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="session")
def extension_zip(tmp_path_factory):
    import bl_pkg

    out = tmp_path_factory.mktemp("build") / "ldrm.zip"
    assert bl_pkg.cli_extension(["validate", ROOT]) == 0
    assert bl_pkg.cli_extension(["build", "--source-dir", ROOT, "--output-filepath", str(out)]) == 0
    return out


@pytest.fixture(scope="session")
def ldrm(extension_zip):
    """The installed, enabled extension's module (``bl_ext.user_default.ldrm``)."""
    import importlib

    bpy.ops.wm.read_homefile(use_empty=True)
    res = bpy.ops.extensions.package_install_files(filepath=str(extension_zip), repo="user_default",
                                                   enable_on_install=True)
    assert res == {"FINISHED"}
    mod = importlib.import_module(bh.MODULE)
    yield mod
    shutil.rmtree(_RESOURCES, ignore_errors=True)


@pytest.fixture(autouse=True)
def clean_file(ldrm):
    """An empty file for every test, with the extension still enabled."""
    bpy.ops.wm.read_homefile(use_empty=True)
    assert hasattr(bpy.types.Light, "ldrm"), "the ldrm extension is not registered"
    # EEVEE allocates and clears its whole shadow pool on every render: in software GL the default 512 MB cost
    # 0.6 of 6 CPU seconds for a 32 x 32 render (measured); 128 MB still holds 512 shadow pages, far more than
    # any test scene uses (128 spots). Tests of the pool itself set their own size.
    bpy.context.scene.eevee.shadow_pool_size = "128"
    yield
