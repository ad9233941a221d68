"""``ldrm.attach``: project an existing cube atlas (one image or a sequence) from the active point light.

For a map made elsewhere, for example rendered from a fire simulation, in ldrm's 3 x 2 atlas layout. A
``manifest.json`` beside the file gives the layout and the frames; without one, the layout is inferred from the
image size (with the given border) and a numbered file name is played as a sequence of the numbered files
found beside it, file N on scene frame N.
"""

from __future__ import annotations

import os

import bpy
from bpy.props import EnumProperty, IntProperty, StringProperty

from ..ldrm_addon import naming
from ..ldrm_addon.bake import MANIFEST, load_manifest
from ..ldrm_addon.cubemap import CubeLayout
from ..ldrm_addon.errors import BakeIOError, LdrmError, ParameterError
from .common import PointLightPoll, active_point_light
from .finish import map_finished

def _sequence_range(path: str) -> tuple[int, int] | None:
    """(first, last) file numbers of the contiguous run of numbered siblings that contains ``path``."""
    return naming.sequence_range(path, os.listdir(os.path.dirname(path) or "."))


def _image_size(path: str) -> tuple[int, int]:
    img = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = img.size
    finally:
        bpy.data.images.remove(img)
    if w == 0 or h == 0:
        raise BakeIOError(f"{path} could not be read as an image; pick an EXR or PNG cube atlas")
    return w, h


def attach_file(light, filepath: str, mode: str = "AUTO", border: int = 1, scene=None) -> dict:
    """Attach ``filepath`` to ``light``; returns what was attached (layout, frames) for the report."""
    path = os.path.normpath(bpy.path.abspath(filepath))
    if not os.path.isfile(path):
        raise BakeIOError(f"{path} does not exist; pick an existing cube atlas image")
    folder = os.path.dirname(path)
    manifest = load_manifest(folder)
    if manifest is not None and manifest.get("kind") == "ldrm":
        layout = CubeLayout.from_manifest(manifest["layout"])
        names = {e["file"]: e["frame"] for e in manifest.get("files", [])}
        if os.path.basename(path) not in names:
            raise ParameterError(f"{os.path.basename(path)} is not listed in {MANIFEST} beside it; pick one of "
                                 f"its frames")
        first, last = manifest["frames"]["first"], manifest["frames"]["last"]
        first_file = os.path.join(folder, naming.frame_file(manifest["file_pattern"], first))
        sequence = mode != "SINGLE" and last > first
        if not sequence:
            first = last = names[os.path.basename(path)]
            first_file = path
    else:
        w, h = _image_size(path)
        layout = CubeLayout.from_image_size(w, h, border)
        rng = _sequence_range(path) if mode != "SINGLE" else None
        if mode == "SEQUENCE" and rng is None:
            raise ParameterError(f"{os.path.basename(path)} has no frame number in its name, so it cannot be "
                                 f"played as a sequence; choose Single Image")
        sequence = rng is not None and (rng[1] > rng[0] or mode == "SEQUENCE")
        if sequence:
            first, last = rng
            first_file = naming.sequence_file(path, first)
        else:
            first = last = bpy.context.scene.frame_start
            first_file = path
    shared = light.ldrm.share_bake  # an attached map is the light's own: it no longer shares another's bake
    if shared is not None:
        light.ldrm.share_bake = None
    map_finished(light, scene or bpy.context.scene, first_file, layout.size, layout.border, first, last - first + 1, first,
                 sequence)
    return {"size": layout.size, "border": layout.border, "first": first, "last": last, "sequence": sequence,
            "unshared": shared.name if shared is not None else None}


class LDRM_OT_attach(PointLightPoll, bpy.types.Operator):
    """Project an existing cube-map atlas (an image or sequence in ldrm's 3 x 2 layout) from the light"""

    bl_idname = "ldrm.attach"
    bl_label = "Attach Cube Map"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="File", subtype="FILE_PATH",
                             description="A cube atlas image (EXR or PNG), or one frame of a numbered sequence")
    filter_image: bpy.props.BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    filter_folder: bpy.props.BoolProperty(default=True, options={"HIDDEN", "SKIP_SAVE"})
    mode: EnumProperty(name="Frames", default="AUTO",
                       description="Play a numbered file as a sequence, or use one image on every frame",
                       items=[("AUTO", "Auto", "A numbered file plays as a sequence, anything else as one image"),
                              ("SINGLE", "Single Image", "Use this one image on every frame"),
                              ("SEQUENCE", "Sequence", "Play the numbered files beside this one")])
    border: IntProperty(name="Border", default=1, min=0, max=8,
                        description="Texels around each face in the atlas (used when there is no manifest)")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        try:
            obj = active_point_light(context)
            if not self.filepath:
                raise ParameterError("no file given; pick a cube atlas image")
            info = attach_file(obj.data, self.filepath, self.mode, self.border, context.scene)
        except LdrmError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        frames = f"frames {info['first']}-{info['last']}" if info["sequence"] else "single image"
        unshared = f"; it no longer shares the bake of {info['unshared']}" if info["unshared"] else ""
        self.report({"INFO"}, f"{obj.name}: attached {info['size']}-texel cube map, {frames}{unshared}")
        return {"FINISHED"}


classes = (LDRM_OT_attach,)
register, unregister = bpy.utils.register_classes_factory(classes)
