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


# Expensive measurements that scripts/test.sh runs on one line only when two lines share Python, numpy and
# OpenImageIO (5.2 and 5.3 today): LDRM_RENDERS_MEASURED_ON names the line that runs them in the same run. Each
# one's code path still runs on this line in the cheaper test named with it; what is left unmeasured here is only
# Blender's own rendering of the same set-up, or the same commands run again. The EEVEE fidelity tests of the
# default method (the shell's and the halftone's wall pattern, the near wall) and every Blender-data test still
# run on every line.
MEASURED_ON_ONE_LINE = {
    # the SPOTS method's wall pattern against Cycles (5.3: 47 CPU s with the first EEVEE shader compile); the
    # cluster's EEVEE render: test_real_shadows_and_a_second_white_light_stays_white, test_only_spots_*
    "test_eevee.py::test_eevee_wall_pattern_matches_cycles": "test_real_shadows_and_a_second_white_light_stays_white",
    # eight renders of the toggle (18 CPU s); the toggle itself: test_untick_hides_either_methods_helpers_*
    "test_state.py::test_untick_renders_a_plain_light_in_both_engines_and_tick_brings_the_ldrm_back":
        "test_untick_hides_either_methods_helpers_and_tick_shows_them",
    # Blender's penumbra at the paper's levels (20 CPU s: shaders compiled for their ray and step counts); the
    # levels the operator applies: test_the_documented_table_is_what_the_operator_applies
    "test_paper_settings.py::test_penumbra_width_follows_the_setting_in_both_engines":
        "test_the_documented_table_is_what_the_operator_applies",
    # the transparent shell's re-bake render (12 CPU s); the halftone's ([0.06]) still renders here, and the
    # re-bake's refit: test_state.py::test_rebake_with_a_new_seed_refits_the_eevee_cluster
    "test_eevee_shell.py::test_rebake_with_a_new_seed_shows_the_new_map_in_eevee[0.0]":
        "test_rebake_with_a_new_seed_shows_the_new_map_in_eevee[0.06]",
    # a Flamenco job with a frame gap, a named light and another scene, its six commands run and compared with a
    # full bake (9 CPU s); the batch command's chunks, finish and reuse on this line:
    # test_batch.py::test_flamenco_plain_api_submission_runs_locally_and_equals_a_full_bake
    "test_batch.py::test_flamenco_frame_lists_named_lights_and_scene":
        "test_flamenco_plain_api_submission_runs_locally_and_equals_a_full_bake",
}


def pytest_collection_modifyitems(config, items):
    line = os.environ.get("LDRM_RENDERS_MEASURED_ON")
    if not line:
        return
    for item in items:
        cheaper = MEASURED_ON_ONE_LINE.get(item.nodeid.rsplit("/", 1)[-1])
        if cheaper:
            item.add_marker(pytest.mark.skip(reason=f"measured on Blender {line} in this run; its code path "
                                                    f"runs here in {cheaper}"))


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
