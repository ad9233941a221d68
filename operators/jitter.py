"""Dancing shadows as keyframes on the light object's delta location (paper 5.2).

Delta location adds to the object's own location, so the motion is relative to wherever the artist puts the
light (its rest position) and moving the light later keeps working. Keyframes, not drivers: they survive files
opened with Python auto-run off. Re-running replaces the curves instead of adding to them.
"""

from __future__ import annotations

import zlib

import bpy
import numpy as np

from ..ldrm_addon.errors import LdrmError
from ..ldrm_addon.jitter import shadow_offsets
from .. import compat
from . import flame_fan
from .common import PointLightPoll, active_point_light, scene_frames

DATA_PATH = "delta_location"
GROUP = "LDRM Dancing Shadows"


def remove_jitter(obj) -> None:
    compat.remove_keys(obj, DATA_PATH)
    obj.delta_location = (0.0, 0.0, 0.0)
    flame_fan.hold_at_rest(obj, flame_fan.fan_planes(obj))  # the flame follows: it stays on its fuel


def object_seed(obj) -> int:
    """Each object wanders on its own path, also when several share one light data block."""
    return (obj.data.ldrm.seed * 1_000_003 + zlib.crc32(obj.name.encode("utf-8"))) & 0x7FFFFFFF


def apply_jitter(obj, scene) -> int:
    """Write (or remove, at amplitude 0) the dancing-shadow keyframes of ``obj``; returns the key count."""
    s = obj.data.ldrm
    remove_jitter(obj)
    if s.jitter_amplitude <= 0.0:
        return 0
    first, last = scene_frames(scene)
    frames = np.arange(first, last + 1, dtype=np.float64)
    fps = scene.render.fps / scene.render.fps_base
    offsets = shadow_offsets(frames, fps, s.jitter_amplitude, s.jitter_speed, object_seed(obj))
    for axis in range(3):
        compat.write_keys(obj, DATA_PATH, axis, frames, offsets[:, axis], "LINEAR", group=GROUP)
    # The flame fan cancels the wander (flame_fan.hold_at_rest): whoever changes the dancing shadows keeps the
    # flame on its torch, without a flame re-bake.
    flame_fan.hold_at_rest(obj, flame_fan.fan_planes(obj))
    return 3 * len(frames)


class LDRM_OT_shadow_jitter(PointLightPoll, bpy.types.Operator):
    """Make the light wander around its rest position so its shadows dance (Delta Location keyframes)"""

    bl_idname = "ldrm.shadow_jitter"
    bl_label = "Dancing Shadows"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        try:
            obj = active_point_light(context)
            keys = apply_jitter(obj, context.scene)
        except LdrmError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{obj.name}: {keys} dancing-shadow keys" if keys else
                    f"{obj.name}: dancing shadows removed (Shadow Jitter is 0)")
        return {"FINISHED"}


classes = (LDRM_OT_shadow_jitter,)
register, unregister = bpy.utils.register_classes_factory(classes)
