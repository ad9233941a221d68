"""The node tree of an LDRM point light: Emission colour = projection(TexCoord > Normal) x strength.

Texture Coordinate > Normal in a light's node tree is the direction from the light's centre in the light
object's local space (measured: tests/blender/test_projection.py), so the map turns with the lamp. Cycles
honours this tree; EEVEE ignores light node trees. Nodes are found by name and created only when missing, so attaching twice never
duplicates anything.
"""

from __future__ import annotations

import os

import bpy

from .. import compat
from ..ldrm_addon import naming
from . import projection

N_COORD, N_PROJ, N_EMIT, N_OUT = "LDRM Direction", "LDRM Projection", "Emission", "Light Output"


def node(tree, name, idname, location, label: bool = False):
    """Get or create the node ``name`` of type ``idname`` in ``tree`` (a node of another type under that name is
    replaced); ``label`` shows the name on the node too."""
    n = tree.nodes.get(name)
    if n is not None and n.bl_idname != idname:
        tree.nodes.remove(n)
        n = None
    if n is None:
        n = tree.nodes.new(idname)
        n.name = name
        if label:
            n.label = name
        n.location = location
    return n



OWNER_KEY = "ldrm_light"


def map_owner(light: bpy.types.Light) -> str | None:
    """The name of the light whose baked map ``light`` plays when that map is not its own (a Shift+D copy
    before its first bake), else None."""
    group = light.ldrm.projection
    if group is None or owned(light, "projection") is not None:
        return None
    return str(group.get(OWNER_KEY) or "another light")


def owned(light: bpy.types.Light, attr: str, settings: str = "ldrm", owner_key: str = OWNER_KEY):
    """``light.<settings>.<attr>`` if it belongs to ``light``, else None (a new one is then made).

    A duplicated light shares its original's group and image (or flame material, mesh, image) until its first
    bake; it must get its own rather than retarget the original's. The data block records its owner's name
    under ``owner_key``: the owner keeps it, and a light that merely shares it gives it up. An unshared block
    whose owner was renamed stays with its light.
    """
    value = getattr(getattr(light, settings), attr)
    if value is None:
        return None
    if value.get(owner_key) == light.name:
        return value
    shared = any(other != light and getattr(getattr(other, settings, None), attr, None) == value
                 for other in bpy.data.lights)
    return None if shared else value


def blend_relative(filepath: str) -> str:
    """``filepath`` as a '//' path relative to the saved .blend when possible (it then moves with the project)."""
    if bpy.data.filepath:
        try:
            return bpy.path.relpath(filepath)
        except ValueError:  # another drive on Windows
            pass
    return filepath


def ensure_image(light: bpy.types.Light, filepath: str, sequence: bool) -> bpy.types.Image:
    """Get or create the light's map image, pointing at ``filepath`` (stored '//'-relative when possible)."""
    path = blend_relative(filepath)
    img = owned(light, "image")
    if img is None:
        img = bpy.data.images.load(filepath, check_existing=False)
        img.name = f"LDRM {light.name}"
    img.filepath = path
    img.source = "SEQUENCE" if sequence else "FILE"
    img.colorspace_settings.name = "Linear Rec.709" if filepath.lower().endswith(".exr") else "sRGB"
    img.alpha_mode = "NONE"
    img.reload()
    img[OWNER_KEY] = light.name
    light.ldrm.image = img
    return img


def attach(light: bpy.types.Light, first_file: str, face_size: int, border: int, first: int, count: int,
           file_first: int, sequence: bool, interpolation: str = "Linear") -> bpy.types.NodeTree:
    """Make ``light``'s node tree project the cube atlas starting at ``first_file``; returns the light tree."""
    img = ensure_image(light, first_file, sequence)
    group = projection.ensure_projection_group(owned(light, "projection"), light.name)
    group[OWNER_KEY] = light.name
    light.ldrm.projection = group
    projection.configure_projection(group, img, face_size, border, first, count, file_first, sequence,
                                    interpolation)
    return _project(light, group)


def share(light: bpy.types.Light, source: bpy.types.Light) -> bpy.types.NodeTree:
    """Make ``light``'s node tree play ``source``'s map: the same projection group and image, so a re-bake of
    ``source`` plays in both (*Share Bake Of*); returns the light tree."""
    light.ldrm.projection, light.ldrm.image = source.ldrm.projection, source.ldrm.image
    return _project(light, source.ldrm.projection)


def _project(light: bpy.types.Light, group: bpy.types.NodeTree) -> bpy.types.NodeTree:
    """``light``'s node tree: its light-local direction (TexCoord > Normal) through the projection ``group``
    into an Emission of the light's LDRM strength."""
    tree = compat.ensure_light_tree(light)
    coord = node(tree, N_COORD, "ShaderNodeTexCoord", (-600, 0))
    proj = node(tree, N_PROJ, "ShaderNodeGroup", (-350, 0))
    proj.node_tree = group
    emit = node(tree, N_EMIT, "ShaderNodeEmission", (-100, 0))
    out = node(tree, N_OUT, "ShaderNodeOutputLight", (150, 0))
    for other in tree.nodes:  # a new 5.1+ light's own output must not stay the active one
        if other.bl_idname == "ShaderNodeOutputLight" and other != out:
            other.is_active_output = False
    out.is_active_output = True
    tree.links.new(coord.outputs["Normal"], proj.inputs["Direction"])
    tree.links.new(proj.outputs["Color"], emit.inputs["Color"])
    emit.inputs["Strength"].default_value = light.ldrm.strength
    compat.set_light_tree_enabled(light, True, emit.outputs["Emission"])
    return tree


def detach(light: bpy.types.Light) -> None:
    """Return the light to a plain point light: the map's nodes stay, but a plain Emission drives the output
    (``Light.use_nodes`` does nothing from Blender 5.1, compat.py)."""
    if light.node_tree is not None:
        compat.set_light_tree_enabled(light, False)


def is_attached(light: bpy.types.Light) -> bool:
    tree = light.node_tree
    return bool(tree is not None and N_PROJ in tree.nodes and N_EMIT in tree.nodes
                and light.ldrm.projection is not None and light.ldrm.image is not None)


def is_projecting(light: bpy.types.Light) -> bool:
    """True when the map drives the light's emission (attached and not switched off)."""
    return is_attached(light) and compat.light_tree_surface(light) == light.node_tree.nodes[N_EMIT]


def reattach(light: bpy.types.Light) -> None:
    """Switch a previously attached map back on (after the LDRM checkbox was unticked and ticked again)."""
    if is_attached(light):
        compat.set_light_tree_enabled(light, True, light.node_tree.nodes[N_EMIT].outputs["Emission"])
        set_strength(light)


def set_strength(light: bpy.types.Light) -> None:
    tree = light.node_tree
    if tree is not None and N_EMIT in tree.nodes and N_PROJ in tree.nodes:
        tree.nodes[N_EMIT].inputs["Strength"].default_value = light.ldrm.strength


def bake_first_file(folder: str, pattern: str, first: int) -> str:
    return os.path.join(folder, naming.frame_file(pattern, first))
