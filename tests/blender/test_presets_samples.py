"""Presets, the one-click torch, the panel's bake status, and the sample scenes (operators/presets.py, status.py).

Bakes are tiny (8 px faces, 1-4 frames) so the file runs in seconds; the sample scenes are opened from the
repository and baked into tmp_path, never saved back.
"""

import os

import bpy
import numpy as np
import pytest

import blender_helpers as bh

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SAMPLES = ("torch_corridor.blend", "candle_table.blend", "campfire.blend")
UV_GROUP = "LDRM Cube Atlas UV"
KEY_TOL = 1e-4   # float32 keyframes of powers up to a few hundred watts, relative


def _counts():
    return {"lights": len(bpy.data.lights), "objects": len(bpy.data.objects), "groups": len(bpy.data.node_groups),
            "materials": len(bpy.data.materials), "actions": len(bpy.data.actions)}


def _energy_at(light, frame):
    ad = light.animation_data
    from bpy_extras import anim_utils

    cb = anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)
    fc = next(fc for fc in cb.fcurves if fc.data_path == "energy")
    return fc.evaluate(frame)


def test_apply_preset_sets_values(ldrm):
    obj = bh.add_point_light("Lamp")
    assert bpy.ops.ldrm.apply_preset(preset="candle") == {"FINISHED"}
    p = ldrm.ldrm_addon.presets.get("candle")
    light = obj.data
    assert light.ldrm.enabled
    for name, value in p.ldrm.items():
        assert getattr(light.ldrm, name) == pytest.approx(value, rel=1e-6), name
    assert light.energy == pytest.approx(p.light["energy"])
    assert light.shadow_soft_size == pytest.approx(p.light["shadow_soft_size"])
    assert light.ldrm.jitter_amplitude == pytest.approx(p.jitter[0])
    assert light.ldrm_flame.enabled and light.ldrm_flame.planes == p.fan["planes"]
    assert light.ldrm_flame.width == p.flame["width"]
    assert light.ldrm_status.preset == "candle"
    assert bpy.ops.ldrm.apply_preset.poll()
    bpy.ops.object.select_all(action="DESELECT")
    bpy.context.view_layer.objects.active = None
    assert not bpy.ops.ldrm.apply_preset.poll()  # greyed out without a point light


def test_apply_preset_is_registered_for_undo(ldrm):
    rna = bpy.ops.ldrm.apply_preset.get_rna_type()
    assert {"REGISTER", "UNDO"} <= set(ldrm.operators.presets.LDRM_OT_apply_preset.bl_options)
    assert "torch" in [i.identifier for i in rna.properties["preset"].enum_items]


def test_quake_style_keys_power_and_replaces_itself(ldrm):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 60
    scene.render.fps = 24
    obj = bh.add_point_light("Lamp", energy=100.0)
    bpy.ops.ldrm.apply_preset(preset="quake_1")
    curve = ldrm.ldrm_addon.presets.quake_style_curve(1, np.arange(1, 61), 24.0)
    for f in (1, 5, 12, 33, 60):
        assert _energy_at(obj.data, f) == pytest.approx(100.0 * curve[f - 1], rel=KEY_TOL)
    bpy.ops.ldrm.apply_preset(preset="quake_4")  # base power stays 100 W, not the keyed value
    curve4 = ldrm.ldrm_addon.presets.quake_style_curve(4, np.arange(1, 61), 24.0)
    fcs = [fc for fc in obj.data.animation_data.action.layers[0].strips[0].channelbags[0].fcurves
           if fc.data_path == "energy"]
    assert len(fcs) == 1
    assert _energy_at(obj.data, 3) == pytest.approx(100.0 * curve4[2], rel=KEY_TOL)
    bpy.ops.ldrm.apply_preset(preset="quake_0")
    assert ldrm.operators.presets.style_fcurve(obj.data) is None
    assert obj.data.energy == pytest.approx(100.0)


def test_add_torch_needs_a_saved_file(ldrm):
    with pytest.raises(RuntimeError, match="save the blend file first"):
        bpy.ops.ldrm.add_torch()
    assert len(bpy.data.lights) == 0


def test_add_torch_twice_makes_two_independent_torches(ldrm, tmp_path):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 3
    bh.save_blend(tmp_path / "empty.blend")
    scene.cursor.location = (1.0, 2.0, 0.5)
    assert bpy.ops.ldrm.add_torch(eevee=False) == {"FINISHED"}
    torch = bpy.context.active_object
    assert torch.type == "LIGHT" and torch.data.type == "POINT"
    assert tuple(torch.location) == pytest.approx((1.0, 2.0, 0.5))
    light = torch.data
    assert light.ldrm.enabled and ldrm.node_groups.light_tree.is_projecting(light) and light.ldrm.baked_last == 3
    folder = ldrm.operators.common.bake_folder(light)
    assert sorted(f for f in os.listdir(folder) if f.endswith(".exr")) == [f"ldrm_000{i}.exr" for i in (1, 2, 3)]
    assert len(ldrm.operators.flame.fan_planes(torch)) == light.ldrm_flame.planes
    jitter = [fc for fc in torch.animation_data.action.layers[0].strips[0].channelbags[0].fcurves
              if fc.data_path == "delta_location"]
    assert len(jitter) == 3 and all(len(fc.keyframe_points) == 3 for fc in jitter)
    before = _counts()

    assert bpy.ops.ldrm.add_torch(eevee=False) == {"FINISHED"}
    second = bpy.context.active_object
    assert second != torch and second.data != light
    assert second.data.ldrm.seed != light.ldrm.seed  # they flicker independently
    assert ldrm.operators.common.bake_folder(second.data) != folder
    after = _counts()
    assert after["lights"] == before["lights"] + 1
    assert [g.name for g in bpy.data.node_groups].count(UV_GROUP) == 1  # shared, not duplicated
    assert len([g for g in bpy.data.node_groups if g.name.startswith(UV_GROUP)]) == 1
    assert after["materials"] == before["materials"] + 1  # one flame material per light


def test_add_torch_sets_up_eevee(ldrm, tmp_path):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 2
    bh.save_blend(tmp_path / "eevee.blend")
    assert bpy.ops.ldrm.add_torch(flame=False) == {"FINISHED"}
    obj = bpy.context.active_object
    light = obj.data
    assert light.ldrm.eevee_active
    # the default EEVEE method: a twin light and its shadow shell, two objects (the spot cluster made 128)
    assert sorted(o.get("ldrm_eevee_shell") for o in obj.children if "ldrm_eevee_shell" in o) == ["shell", "twin"]
    assert not ldrm.operators.eevee_helpers.EeveeHelpers(light).spots()


def test_status_reports_and_flags_outdated_bakes(ldrm, tmp_path):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 2
    obj = bh.add_point_light("Lamp")
    s = obj.data.ldrm
    s.enabled, s.auto_size, s.size = True, False, 8
    s.directory = str(tmp_path / "lamp")
    status = ldrm.operators.status
    assert status.ldrm_status(obj.data, scene) is None
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    st = status.ldrm_status(obj.data, scene)
    assert (st["first"], st["last"], st["size"]) == (1, 2, 8)
    assert st["bytes"] > 0 and st["time"] > 0 and not st["outdated"]
    s.contrast = s.contrast + 0.5
    st = status.ldrm_status(obj.data, scene)
    assert st["outdated"] and st["reasons"] == ["contrast"]
    s.contrast = s.contrast - 0.5
    assert not status.ldrm_status(obj.data, scene)["outdated"]
    scene.frame_end = 5
    assert status.ldrm_status(obj.data, scene)["reasons"] == ["frame range"]

    class Layout:  # what the panel would show
        def __init__(self):
            self.lines = []

        def column(self, align=False):
            return self

        def label(self, text="", icon="NONE"):
            self.lines.append(text)

    lay = Layout()
    status.draw_status(lay, obj.data, scene)
    assert any("frames 1-2" in t and "8 px" in t for t in lay.lines)
    assert any(t.startswith("Outdated") for t in lay.lines)


@pytest.mark.parametrize("name", SAMPLES)
def test_sample_scene_opens_and_bakes(ldrm, tmp_path, name):
    path = os.path.join(ROOT, "sample_blends", name)
    bpy.ops.wm.open_mainfile(filepath=path)
    # Saved by the oldest supported line (sample_blends/make_samples.py run with 4.5): every line opens it
    # without a "file saved by a newer Blender" warning.
    assert tuple(bpy.data.version[:2]) == ldrm.compat.SUPPORTED_LINES[0], (
        f"{name} was saved by Blender {bpy.data.version}; regenerate it with the oldest supported line "
        f"(LDRM_BLENDER=4.5: .venv/blender-4.5/bin/python sample_blends/make_samples.py)")
    scene = bpy.context.scene
    lights = ldrm.operators.common.ldrm_light_objects(scene)
    assert lights, f"{name} has no LDRM light"
    assert scene.camera is not None
    # EEVEE's bounce light: a volume probe around every LDRM light and the camera
    probe = scene.objects["Bounce Light"]
    assert probe.type == "LIGHT_PROBE" and probe.data.type == "VOLUME"
    inside = probe.matrix_world.inverted()
    for obj in lights + [scene.camera]:
        assert all(abs(c) <= 1.0 for c in inside @ obj.matrix_world.translation), f"{obj.name} is outside the probe"
    scene.frame_start, scene.frame_end = 1, 2
    for obj in lights:
        s = obj.data.ldrm
        s.auto_size, s.size = False, 8
        s.directory = str(tmp_path / obj.data.name)
    assert bpy.ops.ldrm.bake(all_lights=True) == {"FINISHED"}
    common = ldrm.operators.common
    for obj in lights:
        assert ldrm.node_groups.light_tree.is_projecting(obj.data) and obj.data.ldrm.baked_last == 2
        source = common.bake_source(obj.data)  # the light itself, or the one whose bake it shares
        assert os.path.isfile(tmp_path / source.name / "ldrm_0002.exr")
        assert obj.data.ldrm.projection == source.ldrm.projection
    baked = common.bake_objects(scene, lights)
    assert sorted(os.listdir(tmp_path)) == sorted(o.data.name for o in baked)  # nothing baked twice
    if name == "campfire.blend":  # one fire: three lights, one bake, each light turned another way
        assert len(lights) == 3 and len(baked) == 1
        assert len({tuple(round(a, 3) for a in o.rotation_euler) for o in lights}) == 3


# The campfire in EEVEE against Cycles: each engine's LDRM render over its own plain lights' (direct light only,
# no flames), EEVEE over Cycles. Measured here 1.019 (1.085 / 1.065) with the halftone in its lights' close
# shells; 0.948 with the transparent shell, 0.74 with the halftone opened for the lights' radius, not their shells.
SAMPLE_LEVEL_TOL = 0.15


def test_the_campfire_sample_renders_in_eevee_at_cycles_level(ldrm, tmp_path):
    """The campfire (three 25 cm lights of one fire, their stand-ins' shells pressed close by the logs) is as
    bright over its plain lights in EEVEE as in Cycles."""
    from test_eevee import eevee_settings

    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", "campfire.blend"))
    scene = bpy.context.scene
    bh.save_blend(tmp_path / "campfire.blend")  # the bake goes beside the copy
    scene.frame_start = scene.frame_end = 12
    lights = ldrm.operators.common.ldrm_light_objects(scene)
    for obj in lights:
        obj.data.ldrm.auto_size, obj.data.ldrm.size = False, 16
        obj.data.ldrm_flame.enabled = False
    assert bpy.ops.ldrm.bake(all_lights=True) == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable(all_lights=True) == {"FINISHED"}
    kinds = {o.data.get("ldrm_shell_kind") for o in scene.objects if o.get("ldrm_eevee_shell") == "twin"}
    assert kinds == {"halftone"}  # radius / half-size 0.83: the response follows the 30 cm shell
    res = (96, 54)
    level = {}
    for engine in ("cycles", "eevee"):
        if engine == "cycles":
            bh.cycles(scene, res=res, samples=8, bounces=0)
        else:
            eevee_settings(scene, res=res, samples=4)
            scene.eevee.use_raytracing = scene.eevee.use_fast_gi = False  # direct light, as Cycles' 0 bounces
            bpy.data.objects.remove(scene.objects["Bounce Light"])  # and none of the probe's baked bounce
        on = bh.luminance(bh.render(tmp_path / f"{engine}_ldrm.exr", frame=12))
        for obj in lights:
            obj.data.ldrm.enabled = False
        off = bh.luminance(bh.render(tmp_path / f"{engine}_plain.exr", frame=12))
        for obj in lights:
            obj.data.ldrm.enabled = True
        cap = np.percentile(off, 99.9)  # a few fireflies would decide the means
        level[engine] = np.minimum(on, cap).mean() / np.minimum(off, cap).mean()
    print(f"campfire, LDRM over plain lights: Cycles {level['cycles']:.3f}, EEVEE {level['eevee']:.3f}")
    assert level["eevee"] / level["cycles"] == pytest.approx(1.0, abs=SAMPLE_LEVEL_TOL)
