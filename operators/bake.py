"""``ldrm.bake``: bake the LDRM of the active point light (or of every enabled LDRM light) and attach it.

From a script or the command line the bake runs to the end in ``execute``; from the UI it runs modally, a few
frames per timer tick, with a progress bar, and Esc cancels it. Either way the previous bake stays in place
until a new one has every frame (the engine's staging-folder swap).
"""

from __future__ import annotations

import time

import bpy
from bpy.props import BoolProperty

from ..ldrm_addon.bake import LDRM_PATTERN, ldrm_frame_bake
from ..ldrm_addon.errors import LdrmError
from ..node_groups import light_tree
from .common import (LdrmLightsPoll, ModalBake, active_point_light, bake_folder, bake_objects, claim_own_bake,
                     ldrm_light_objects, scene_frames, sharers)
from .finish import map_finished
from .scene_needs import resolve_params


class _Job:
    """One light's bake: the engine's FrameBake plus what is needed to attach the result."""

    def __init__(self, obj, scene):
        self.obj = obj
        self.light = obj.data
        self.claimed = claim_own_bake(self.light)
        self.params, reasons = resolve_params(obj, scene)
        self.first, self.last = scene_frames(scene)
        self.folder = bake_folder(self.light)
        self.bake = ldrm_frame_bake(self.params, self.folder, self.first, self.last, auto_size=reasons)

    def finish(self, scene) -> None:
        self.bake.commit()
        p = self.params
        map_finished(self.light, scene, light_tree.bake_first_file(self.folder, LDRM_PATTERN, self.first), p.size,
                     p.border, self.first, self.last - self.first + 1, self.first, sequence=True)


class LDRM_OT_bake(LdrmLightsPoll, ModalBake, bpy.types.Operator):
    """Bake the light's flickering radiance cube map over the scene's frame range and project it (Esc cancels)"""

    bl_idname = "ldrm.bake"
    bl_label = "Bake LDRM"
    bl_options = {"REGISTER", "UNDO"}

    all_lights: BoolProperty(name="All LDRM Lights", default=False,
                             description="Bake every point light in the scene that has LDRM enabled, instead of "
                                         "only the active one")

    def _objects(self, context) -> list:
        """The lights to bake: a light that shares another's bake (Share Bake Of) stands for that light."""
        if self.all_lights:
            objs = ldrm_light_objects(context.scene)
            if not objs:
                raise LdrmError("no point light in this scene has LDRM enabled; enable LDRM on a point light")
        else:
            objs = [active_point_light(context)]
        return bake_objects(context.scene, objs)

    def _start(self, context) -> None:
        self._scene = context.scene
        self._lights = self._objects(context)
        self._pending = list(self._lights)
        self._job = None
        self._claimed = []
        self._frames_total = len(self._lights) * (context.scene.frame_end - context.scene.frame_start + 1)
        self._frames_done = 0

    def _advance(self, budget_s: float) -> bool:
        """Bake for about ``budget_s`` seconds; True while work remains."""
        t_end = time.perf_counter() + budget_s
        while True:
            if self._job is None:
                if not self._pending:
                    return False
                self._job = _Job(self._pending.pop(0), self._scene)
                if self._job.claimed:
                    self._claimed.append((self._job.light.name, self._job.claimed))
            more = self._job.bake.step()
            self._frames_done += 1
            if not more:
                self._job.finish(self._scene)
                self._job = None
            if time.perf_counter() >= t_end:
                return self._job is not None or bool(self._pending)

    def _abort(self) -> None:
        # The frames written so far stay in the hidden staging folder, so baking again resumes; the previous
        # bake stays in place until a complete new one replaces it.
        self._job = None

    def _summary(self) -> str:
        names = ", ".join(o.name for o in self._lights)
        shared = [la.name for o in self._lights for la in sharers(o.data)]
        if shared:
            names += f" (shared by {', '.join(shared)})"
        own = "".join(f"; {name} (a copy) now has its own {', '.join(what)}" for name, what in self._claimed)
        return f"baked LDRM of {names} ({self._frames_done} frames){own}"

    def _total(self) -> int:
        return self._frames_total

    def _done(self) -> int:
        return self._frames_done


classes = (LDRM_OT_bake,)
register, unregister = bpy.utils.register_classes_factory(classes)
