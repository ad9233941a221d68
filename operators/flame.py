"""``ldrm.bake_flame``: bake the light's flame sprites and show them as a fan of planes at the light (paper 5, 5.6).

The engine (:func:`ldrm_addon.flame.flame_frame_bake`) writes the sequence; from the UI the bake runs modally with
a progress bar and Esc cancels it, keeping the previous bake (the engine's staging-folder swap). What the bake
is shown with (the material, the fan, the coupling keys) is Blender data, in ``operators/flame_data.py`` and
the modules it names.
"""

from __future__ import annotations

import time

import bpy

from ..ldrm_addon.errors import ParameterError
from ..ldrm_addon.flame import PATTERN_EXR, PATTERN_PNG, flame_frame_bake
from .common import ModalBake, PointLightPoll, active_point_light, is_point_light, scene_frames
from .flame_data import show_flame
from .flame_fan import fan_planes  # noqa: F401  (re-exported: the batch command and the tests count planes)
from .flame_files import flame_folder
from .scene_needs import resolve_flame_params

# ----- baking ---------------------------------------------------------------------------------------------------

class FlameJob:
    """One light's flame bake (the engine's FrameBake) plus what is needed to show the result."""

    def __init__(self, obj, scene, only: tuple[int, int] | None = None):
        self.obj, self.scene = obj, scene
        self.light = light = obj.data
        self.folder = flame_folder(light)
        self.params, reasons = resolve_flame_params(obj, scene)
        self.format = light.ldrm_flame.file_format
        self.first, self.last = scene_frames(scene)
        self.bake = flame_frame_bake(self.params, self.folder, self.first, self.last, self.format, only=only,
                                     auto_size=reasons)

    @property
    def pattern(self) -> str:
        return PATTERN_EXR if self.format == "exr" else PATTERN_PNG

    def finish(self, manifest: dict | None = None) -> dict:
        """Commit (unless ``manifest`` is the committed one) and build or update the fan and the coupling."""
        manifest = manifest if manifest is not None else self.bake.commit()
        return show_flame(self.obj, self.scene, self.folder, manifest, self.format)


def bake_flame_for(obj, scene, progress=None, only: tuple[int, int] | None = None) -> dict | None:
    """Everything ``ldrm.bake_flame`` does, without an operator (for the batch command): bake ``obj``'s flame over
    the scene's frame range, then build the fan and the coupling keys. ``progress(done, total, frame)`` as in
    the engine. With ``only`` (a farm chunk) just those frames are baked and nothing is shown; returns None
    then (and whenever frames of other chunks are still missing), else a summary dict."""
    if not is_point_light(obj):
        raise ParameterError(f"'{obj.name}' is not a point light; flames need a point light")
    job = FlameJob(obj, scene, only=only)
    manifest = job.bake.run(progress, commit=only is None)
    if manifest is None:
        return None
    return job.finish(manifest)


class LDRM_OT_bake_flame(PointLightPoll, ModalBake, bpy.types.Operator):
    """Bake flame sprites over the scene's frame range and show them as a fan of planes at the light (Esc
    cancels and keeps the previous bake)"""

    bl_idname = "ldrm.bake_flame"
    bl_label = "Bake Flame"
    bl_options = {"REGISTER", "UNDO"}

    CANCELLED = "flame bake cancelled; the previous bake is unchanged, and baking again resumes"

    def _start(self, context) -> None:
        self._info = None
        self._job = FlameJob(active_point_light(context), context.scene)

    def _advance(self, budget_s: float) -> bool:
        t_end = time.perf_counter() + budget_s
        more = True
        while more and time.perf_counter() < t_end:
            more = self._job.bake.step()
        if more:
            return True
        self._info = self._job.finish()
        return False

    def _abort(self) -> None:
        self._job = None  # the frames written so far stay staged; the previous bake and fan stay as they were

    def _total(self) -> int:
        return self._job.bake.total

    def _done(self) -> int:
        return self._job.bake.done

    def _summary(self) -> str:
        info = self._info
        s = f"{info['light']}: baked {info['frames']} flame frame(s), {info['planes']} plane(s)"
        return s + (", power coupled to the flame" if info["coupled"] else "")


classes = (LDRM_OT_bake_flame,)
register, unregister = bpy.utils.register_classes_factory(classes)
