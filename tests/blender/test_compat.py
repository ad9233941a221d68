"""The version shims (compat.py) on the Blender line this suite runs on; .ci/run runs it on 4.5, 5.2 and 5.3."""

import os
import re

import bpy
import numpy as np
import pytest

import blender_helpers as bh

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _lines_sh():
    text = open(os.path.join(ROOT, "scripts", "lines.sh"), encoding="utf-8").read()
    return tuple(tuple(int(x) for x in v.split(".")) for v in re.search(r'LDRM_LINES="([^"]+)"', text).group(1).split())


def test_this_blender_is_a_supported_line(ldrm):
    assert ldrm.compat.VERSION in ldrm.compat.SUPPORTED_LINES, (
        f"the suite runs on Blender {bpy.app.version_string}, which is not one of {ldrm.compat.SUPPORTED_LINES}")
    assert ldrm.compat.unsupported_message() is None


def test_every_place_names_the_same_lines(ldrm):
    import tomllib

    lines = ldrm.compat.SUPPORTED_LINES
    assert _lines_sh() == lines
    for a, b in lines:
        assert os.path.isfile(os.path.join(ROOT, "requirements", f"blender-{a}.{b}.txt"))
    with open(os.path.join(ROOT, "blender_manifest.toml"), "rb") as f:
        manifest = tomllib.load(f)
    assert manifest["blender_version_min"] == "{}.{}.0".format(*lines[0])


@pytest.mark.parametrize("version", [(4, 2, 23), (4, 4, 0), (5, 0, 1), (5, 1, 2)])
def test_an_unsupported_blender_gets_one_line_naming_the_supported_ones(ldrm, version):
    msg = ldrm.compat.unsupported_message(version)
    assert msg is not None and "\n" not in msg
    assert "{}.{}.{}".format(*version) in msg and "4.5, 5.2, 5.3" in msg


@pytest.mark.parametrize("version", [(4, 5, 17), (5, 2, 4), (5, 3, 1), (5, 4, 0), (6, 0, 0)])
def test_supported_and_newer_lines_pass(ldrm, version):
    assert ldrm.compat.unsupported_message(version) is None


def test_eevee_engine_id_is_this_blenders(ldrm):
    ids = {e.identifier for e in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
    assert ldrm.compat.EEVEE in ids
    scene = bpy.context.scene
    scene.render.engine = ldrm.compat.EEVEE
    assert ldrm.compat.is_eevee(scene.render.engine)


def test_write_keys_replaces_groups_and_interpolates(ldrm):
    c = ldrm.compat
    obj = bh.add_point_light()
    frames = np.arange(1, 6, dtype=np.float64)
    c.write_keys(obj, "delta_location", 2, frames, frames * 0.1, "LINEAR", group="G")
    fc = c.write_keys(obj, "delta_location", 2, frames, frames * 0.2, "CONSTANT", group="G")  # replaces
    cb = c.channelbag(obj, create=False)
    assert [f.data_path for f in cb.fcurves] == ["delta_location"] and fc.group.name == "G"
    assert len(cb.groups) == 1
    assert fc.evaluate(2.5) == pytest.approx(0.4)  # constant: holds frame 2's value
    assert all(k.interpolation == "CONSTANT" for k in fc.keyframe_points)
    bpy.context.scene.frame_set(3)
    assert obj.delta_location.z == pytest.approx(0.6)


def test_a_tagged_action_is_removed_once_empty_and_shared_actions_keep_slots(ldrm):
    c = ldrm.compat
    light = bh.add_point_light().data
    c.write_keys(light, "energy", 0, [1, 2], [10, 20], tag="mine")
    action = light.animation_data.action
    name = action.name
    assert action.get("mine")
    assert c.remove_keys(light, "energy", tag="mine") == 1
    assert light.animation_data.action is None and name not in bpy.data.actions
    # one action, a slot per ID (the EEVEE cluster's layout)
    shared = bpy.data.actions.new("Shared")
    a, b = (bpy.data.lights.new(n, "SPOT") for n in ("A", "B"))
    c.write_keys(a, "energy", 0, [1, 2], [1, 2], action=shared)
    c.write_keys(b, "energy", 0, [1, 2], [3, 4], action=shared)
    assert len(shared.slots) == 2
    assert c.find_fcurve(a, "energy").evaluate(2) == pytest.approx(2)
    assert c.find_fcurve(b, "energy").evaluate(2) == pytest.approx(4)


def test_light_tree_on_and_off_without_use_nodes(ldrm):
    c = ldrm.compat
    light = bh.add_point_light().data
    tree = c.ensure_light_tree(light)
    emit = tree.nodes.new("ShaderNodeEmission")
    c.set_light_tree_enabled(light, True, emit.outputs["Emission"])
    assert c.light_tree_surface(light) == emit
    c.set_light_tree_enabled(light, False)
    plain = c.light_tree_surface(light)
    if c.VERSION < (5, 1):
        assert plain is None and not light.use_nodes  # use_nodes still works up to 5.0
    else:
        assert plain.name == c.N_PLAIN
        assert tuple(plain.inputs["Color"].default_value) == (1, 1, 1, 1)
        assert plain.inputs["Strength"].default_value == 1.0
    c.set_light_tree_enabled(light, False)  # twice: nothing duplicated
    assert sum(n.name.startswith(c.N_PLAIN) for n in tree.nodes) <= 1
