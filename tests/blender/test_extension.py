"""The extension as Blender's builder packages it and as a user installs it (no rendering)."""

import os
import sys
import zipfile

import bpy
import pytest

import blender_helpers as bh

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

OPERATORS = ("bake", "attach", "shadow_jitter")
LIGHT_SETTINGS = {"enabled", "size", "seed", "frequency", "speed", "octaves", "t_min", "t_max",
                  "jitter_amplitude", "jitter_speed"}
OPERATOR_PROPERTIES = (("bake", "all_lights"), ("attach", "filepath"), ("attach", "mode"), ("attach", "border"))
# Bookkeeping the add-on writes for itself; not drawn in the panel, so they need no tooltip.
INTERNAL = {"rna_type", "name", "baked_first", "baked_last"}


def _names(extension_zip):
    with zipfile.ZipFile(extension_zip) as z:
        return z.namelist()


def test_zip_holds_the_extension(extension_zip):
    names = set(_names(extension_zip))
    for need in ("__init__.py", "blender_manifest.toml", "ui.py", "compat.py", "ldrm_addon/__init__.py",
                 "ldrm_addon/data/cie1931_2deg_cmf.csv", "operators/__init__.py", "node_groups/__init__.py"):
        assert need in names, f"{need} is missing from the package"
    for package in ("ldrm_addon", "operators", "node_groups"):  # every module of the source tree, no fewer
        src = {f"{package}/{f}" for f in os.listdir(os.path.join(ROOT, package)) if f.endswith(".py")}
        assert src <= names, f"not packaged: {sorted(src - names)}"


def test_zip_leaves_out_tests_caches_and_backups(extension_zip):
    names = _names(extension_zip)
    bad = [n for n in names
           if n.startswith("tests/") or "__pycache__/" in n or n.endswith((".blend1", ".pyc", ".zip"))
           or any(part.startswith(".") for part in n.split("/"))]
    assert bad == []


def test_installed_as_a_user_extension(ldrm):
    assert ldrm.__name__ == bh.MODULE == "bl_ext.user_default.ldrm"
    assert bh.MODULE in bpy.context.preferences.addons
    # It runs from the installed copy, not from the source tree.
    assert os.path.realpath(ldrm.__file__).startswith(os.path.realpath(os.environ["BLENDER_USER_RESOURCES"]))
    assert sys.modules[bh.MODULE + ".ldrm_addon.cubemap"].__file__.startswith(os.path.dirname(ldrm.__file__))


@pytest.mark.parametrize("name", OPERATORS)
def test_operator_exists_with_tooltip(ldrm, name):
    rna = getattr(bpy.ops.ldrm, name).get_rna_type()
    assert rna.identifier == f"LDRM_OT_{name}"
    assert rna.description.strip(), f"ldrm.{name} has no tooltip"
    shown = {p.identifier for p in rna.properties if p.identifier != "rna_type" and not p.is_hidden}
    assert shown == {k[1] for k in OPERATOR_PROPERTIES if k[0] == name}, "update OPERATOR_PROPERTIES"


@pytest.mark.parametrize("name, prop", OPERATOR_PROPERTIES)
def test_operator_property_has_tooltip(ldrm, name, prop):
    assert getattr(bpy.ops.ldrm, name).get_rna_type().properties[prop].description.strip()


@pytest.mark.parametrize("name", OPERATORS)
def test_operator_tooltip_has_no_source_indentation(ldrm, name):
    desc = getattr(bpy.ops.ldrm, name).get_rna_type().description
    assert "\n " not in desc, repr(desc)


def test_light_settings_exist_with_tooltips(ldrm):
    ptr = bpy.types.Light.bl_rna.properties["ldrm"]
    props = {p.identifier: p for p in ptr.fixed_type.properties}
    assert LIGHT_SETTINGS <= set(props), f"missing: {sorted(LIGHT_SETTINGS - set(props))}"
    for name, p in props.items():
        if name not in INTERNAL:
            assert p.description.strip(), f"light.ldrm.{name} has no tooltip"
    assert "K" in props["t_min"].description and "K" in props["t_max"].description
    for panel in ("LDRM_PT_light", "LDRM_PT_eevee", "LDRM_PT_flame", "LDRM_PT_flame_simulation"):
        cls = getattr(bpy.types, panel)   # registered, in the Light tab of the Properties editor
        assert (cls.bl_space_type, cls.bl_region_type, cls.bl_context) == ("PROPERTIES", "WINDOW", "data")


def test_disable_and_enable_again_keeps_settings(ldrm):
    light = bpy.data.lights.new("Torch", "POINT")
    light.ldrm.size = 33
    assert bpy.ops.preferences.addon_disable(module=bh.MODULE) == {"FINISHED"}
    try:
        assert not hasattr(bpy.types.Light, "ldrm")
        with pytest.raises(KeyError):
            bpy.ops.ldrm.bake.get_rna_type()
    finally:
        assert bpy.ops.preferences.addon_enable(module=bh.MODULE) == {"FINISHED"}
    assert hasattr(bpy.types.Light, "ldrm")
    assert light.ldrm.size == 33
    assert sys.modules[bh.MODULE] is ldrm
