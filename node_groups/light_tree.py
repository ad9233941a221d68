"""The node tree of an LDRM point light: Emission colour = projection(TexCoord > Normal) x strength.

Texture Coordinate > Normal in a light's node tree is the direction from the light's centre in the light
object's local space (measured, FACTS.md), so the map turns with the lamp. Cycles honours this tree; EEVEE
ignores light node trees. Nodes are found by name and created only when missing, so attaching twice never
duplicates anything.
"""

from __future__ import annotations

import os

import bpy

from . import projection

N_COORD, N_PROJ, N_EMIT, N_OUT = "LDRM Direction", "LDRM Projection", "Emission", "Light Output"


def _node(tree, name, idname, location):
    node = tree.nodes.get(name)
    if node is not None and node.bl_idname != idname:
        tree.nodes.remove(node)
        node = None
    if node is None:
        node = tree.nodes.new(idname)
        node.name = name
        node.location = location
    return node


def _owned(light: bpy.types.Light, attr: str):
    """``light.ldrm.<attr>`` if no other light points at the same data block (a duplicated light shares its
    original's pointers until its first bake; it must get its own, not retarget the original's)."""
    value = getattr(light.ldrm, attr)
    if value is None:
        return None
    for other in bpy.data.lights:
        if other != light and getattr(getattr(other, "ldrm", None), attr, None) == value:
            return None
    return value


def ensure_image(light: bpy.types.Light, filepath: str, sequence: bool) -> bpy.types.Image:
    """Get or create the light's map image, pointing at ``filepath`` (stored '//'-relative when possible)."""
    path = filepath
    if bpy.data.filepath:
        try:
            path = bpy.path.relpath(filepath)
        except ValueError:  # another drive on Windows
            path = filepath
    img = _owned(light, "image")
    if img is None:
        img = bpy.data.images.load(filepath, check_existing=False)
        img.name = f"LDRM {light.name}"
    img.filepath = path
    img.source = "SEQUENCE" if sequence else "FILE"
    img.colorspace_settings.name = "Linear Rec.709" if filepath.lower().endswith(".exr") else "sRGB"
    img.alpha_mode = "NONE"
    img.reload()
    light.ldrm.image = img
    return img


def attach(light: bpy.types.Light, first_file: str, face_size: int, border: int, first: int, count: int,
           file_first: int, sequence: bool, interpolation: str = "Linear") -> bpy.types.NodeTree:
    """Make ``light``'s node tree project the cube atlas starting at ``first_file``; returns the light tree."""
    img = ensure_image(light, first_file, sequence)
    group = projection.ensure_projection_group(_owned(light, "projection"), light.name)
    light.ldrm.projection = group
    projection.configure_projection(group, img, face_size, border, first, count, file_first, sequence,
                                    interpolation)
    light.use_nodes = True
    tree = light.node_tree
    coord = _node(tree, N_COORD, "ShaderNodeTexCoord", (-600, 0))
    proj = _node(tree, N_PROJ, "ShaderNodeGroup", (-350, 0))
    proj.node_tree = group
    emit = _node(tree, N_EMIT, "ShaderNodeEmission", (-100, 0))
    out = _node(tree, N_OUT, "ShaderNodeOutputLight", (150, 0))
    out.is_active_output = True
    tree.links.new(coord.outputs["Normal"], proj.inputs["Direction"])
    tree.links.new(proj.outputs["Color"], emit.inputs["Color"])
    tree.links.new(emit.outputs["Emission"], out.inputs["Surface"])
    emit.inputs["Strength"].default_value = light.ldrm.strength
    return tree


def detach(light: bpy.types.Light) -> None:
    """Return the light to a plain point light (the node tree is kept but ignored)."""
    light.use_nodes = False


def bake_first_file(folder: str, pattern: str, first: int) -> str:
    return os.path.join(folder, pattern.format(frame=first))
