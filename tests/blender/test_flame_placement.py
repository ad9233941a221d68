"""Where the flame sits: on what it burns from, still while its light dances.

* The dancing shadows move the light (keys on its delta location); the flame stays at the light's rest
  position, on its fuel (``operators/flame_fan.hold_at_rest``).
* In the sample scenes the flame's base (its heat source: the light plus the fan's Base Offset) is on the torch
  handle's top, on the candle's wick and on the logs, within BASE_TOL.
"""

import os

import bpy
import numpy as np
import pytest

import blender_helpers as bh

REST_TOL = 1e-5      # m: the fan's world position over the frames (float32 keys)
BASE_TOL = 0.015     # m: the flame's base against the top of what it burns from
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_the_flame_stays_on_its_fuel_while_the_light_dances(ldrm, tmp_path):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 6
    bh.save_blend(tmp_path / "torch.blend")
    scene.cursor.location = (0.5, -0.3, 1.2)
    assert bpy.ops.ldrm.add_torch(eevee=False) == {"FINISHED"}
    torch = bpy.context.view_layer.objects.active
    planes = ldrm.operators.flame.fan_planes(torch)
    assert planes
    light_at, fan_at = [], []
    for f in range(1, 7):
        scene.frame_set(f)
        light_at.append(np.array(torch.matrix_world.translation))
        fan_at.append([np.array(p.matrix_world.translation) for p in planes])
    light_at, fan_at = np.array(light_at), np.array(fan_at)
    moved = np.ptp(light_at, axis=0).max()
    still = np.abs(fan_at - np.array(torch.location)).max()
    print(f"the light dances by up to {1000 * moved:.1f} mm; the fan stays within {1000 * still:.4f} mm of the "
          f"rest position")
    assert moved > 1e-3                     # the dancing shadows are on
    assert still < REST_TOL
    # A turned lamp on a turned parent (a torch carried by a rig): the fan still holds still.
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.rotation_euler = (0.3, 0.0, 1.1)
    torch.parent = rig
    torch.rotation_euler = (0.0, 0.4, -0.7)
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    at = []
    for f in range(1, 7):
        scene.frame_set(f)
        at.append([np.array(p.matrix_world.translation) for p in planes])
    at = np.array(at)
    print(f"on a turned rig: the fan moves by {1000 * np.ptp(at, axis=0).max():.4f} mm")
    assert np.ptp(at, axis=0).max() < REST_TOL
    # Changing the dancing shadows (Dancing Shadows operator, no flame re-bake): the fan follows at once.
    torch.data.ldrm.jitter_amplitude *= 3.0
    torch.data.ldrm.jitter_speed += 1.0
    bh.select_only(torch)
    assert bpy.ops.ldrm.shadow_jitter() == {"FINISHED"}
    at = []
    for f in range(1, 7):
        scene.frame_set(f)
        at.append([np.array(p.matrix_world.translation) for p in planes])
    print(f"after new dancing shadows: the fan moves by {1000 * np.ptp(np.array(at), axis=0).max():.4f} mm")
    assert np.ptp(np.array(at), axis=0).max() < REST_TOL
    # Switching the dancing shadows off removes the fan's counter-motion with them (no flame re-bake needed).
    torch.data.ldrm.jitter_amplitude = 0.0
    ldrm.operators.jitter.apply_jitter(torch, scene)
    assert all(ldrm.compat.find_fcurve(p, "delta_location", 0) is None for p in planes)
    assert all(tuple(p.delta_location) == (0.0, 0.0, 0.0) for p in planes)


def _base(obj):
    """World position of the flame's heat source: the light's rest position plus the Base Offset."""
    return np.array(obj.location) + np.array((0.0, 0.0, obj.data.ldrm_flame.offset))


def _top(obj):
    """World position of the top end of a cylinder along its local Z."""
    me = obj.data
    z = max(v.co.z for v in me.vertices)
    from mathutils import Vector

    return np.array(obj.matrix_world @ Vector((0.0, 0.0, z)))


@pytest.mark.parametrize("blend,light,fuel", [("torch_corridor.blend", "Torch", "Torch Handle"),
                                              ("torch_corridor.blend", "Torch Far", "Torch Far Handle"),
                                              ("candle_table.blend", "Candle", "Candle Wick"),
                                              ("campfire.blend", "Fire 0", "Log 0")])
def test_the_samples_flames_sit_on_what_they_burn_from(ldrm, blend, light, fuel):
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", blend))
    obj, fuel_obj = bpy.data.objects[light], bpy.data.objects[fuel]
    base = _base(obj)
    if fuel.startswith("Log"):
        # the logs lie crossed through the fire's axis: it burns on their top there
        radius = max(abs(v.co.x) for v in fuel_obj.data.vertices)
        top = np.array((obj.location.x, obj.location.y, fuel_obj.matrix_world.translation.z + radius))
    else:
        top = _top(fuel_obj)
    gap = base - top
    print(f"{blend} {light}: flame base {np.round(base, 3)}, top of {fuel} {np.round(top, 3)}: "
          f"gap {1000 * np.linalg.norm(gap):.1f} mm")
    assert np.linalg.norm(gap) < BASE_TOL
    assert bpy.data.version[:2] == (4, 5)   # saved by the oldest supported line: no "newer Blender" warning
