"""The "LDRM Halftone Shell" geometry node groups: the soft light's EEVEE shell sized from the map, every frame.

The shell mesh (``ldrm_addon.shell.halftone_levels``) is a cube of separate cell quads, each with its atlas UV
(face attribute ``ldrm_uv``), a pivot (``ldrm_pivot``) and where it is drawn (``ldrm_level``: renders, the
viewport's coarser set, or both). Per frame this group reads the map file that the light
tree plays on that frame (the same image, and the same frame mapping as ``projection.configure_projection``),
takes each cell's transmission ``tau = Y / peak`` and scales the cell about its pivot to the side
``sqrt(1 - tau ** ((1 + near) / k))`` (``ldrm_addon.shell.dot_side``: EEVEE's filtered soft shadow passes about
``x ** k`` of a halftone of open fraction ``x``; ``near``, the face attribute ``ldrm_near``, corrects for a
receiver close to the shell, ``ldrm_addon.shell.near_exponent``). No Python runs at render time and no driver
is used: the frame comes from the Scene Time node, the constants are node values written here.

Each light gets its own group (it holds the light's image and peak); it is rebuilt in place by every
:func:`configure_halftone`, so re-running never duplicates it.
"""

from __future__ import annotations

import bpy

from ..ldrm_addon.blackbody import LUMINANCE_REC709
from .projection import ProjectionLayout

GROUP = "LDRM Halftone Shell"
UV_ATTR, PIVOT_ATTR, NEAR_ATTR, LEVEL_ATTR = "ldrm_uv", "ldrm_pivot", "ldrm_near", "ldrm_level"
OWNER_KEY = "ldrm_light"
N_OPEN = "LDRM Open"        # the Power node opening tau to tau ** ((1 + near) / k)
N_EXPONENT = "LDRM Exponent"  # the Multiply Add node giving that exponent, (1 + near) / k, per cell
EXPONENT_KEY = "ldrm_exponent"  # on the group: the k it was built with


def ensure_group(existing: bpy.types.NodeTree | None, label: str) -> bpy.types.NodeTree:
    """``existing`` if it is a geometry node group, else a new one named after ``label``."""
    if existing is not None and existing.bl_idname == "GeometryNodeTree":
        return existing
    return bpy.data.node_groups.new(f"{GROUP} ({label})", "GeometryNodeTree")


def _interface(tree) -> None:
    have = [(i.name, i.in_out, i.socket_type) for i in tree.interface.items_tree if i.item_type == "SOCKET"]
    want = [("Geometry", "OUTPUT", "NodeSocketGeometry"), ("Geometry", "INPUT", "NodeSocketGeometry")]
    if sorted(have) != sorted(want):
        tree.interface.clear()
        tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
        tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")


def set_exponent(tree: bpy.types.NodeTree, exponent: float) -> None:
    """Give the group EEVEE's response exponent k (a node value: the scene's shadow step count changed)."""
    node = tree.nodes.get(N_EXPONENT)
    if node is not None:  # (1 + near) / k: inputs 1 and 2 are 1 / k
        node.inputs[1].default_value = node.inputs[2].default_value = 1.0 / exponent
    else:  # a group built before the near correction: a constant exponent
        tree.nodes[N_OPEN].inputs[1].default_value = 1.0 / exponent
    tree[EXPONENT_KEY] = float(exponent)


def configure_halftone(tree: bpy.types.NodeTree, image: bpy.types.Image, layout: ProjectionLayout,
                       interpolation: str, peak: float, exponent: float) -> None:
    """(Re)build ``tree``: scene frame -> the file the light tree shows -> each cell's transmission -> its
    square's size. ``layout`` is :func:`projection.read_projection` of the light's projection group."""
    _interface(tree)
    tree.nodes.clear()
    nodes, links = tree.nodes, tree.links
    x = [0]

    def new(idname, **props):
        n = nodes.new(idname)
        n.location = (x[0], 0)
        x[0] += 180
        for k, v in props.items():
            setattr(n, k, v)
        return n

    def math(op, a, b=None, c=None, clamp=False):
        n = new("ShaderNodeMath", operation=op, use_clamp=clamp)
        for sock, v in zip(n.inputs, (a, b, c)):
            if isinstance(v, bpy.types.NodeSocket):
                links.new(v, sock)
            elif v is not None:
                sock.default_value = v
        return n.outputs[0]

    gin = new("NodeGroupInput")
    # Which file the light tree plays on this frame (projection.configure_projection, ProjectionLayout.
    # shown_files): a sequence held at its ends, or cyclic; a single image ignores the frame.
    frame = math("FLOOR", new("GeometryNodeInputSceneTime").outputs["Frame"])
    if layout.sequence and layout.cyclic:
        number = math("ADD", math("FLOORED_MODULO", math("SUBTRACT", frame, float(layout.frame_start)),
                                  float(max(1, layout.frame_duration))), 1.0 + layout.frame_offset)
    elif layout.sequence:
        rel = math("SUBTRACT", frame, float(layout.frame_start - 1))
        held = math("MINIMUM", math("MAXIMUM", rel, 1.0), float(max(1, layout.frame_duration)))
        number = math("ADD", held, float(layout.frame_offset))
    else:
        number = None
    uv = new("GeometryNodeInputNamedAttribute", data_type="FLOAT_VECTOR")
    uv.inputs["Name"].default_value = UV_ATTR
    tex = new("GeometryNodeImageTexture", interpolation=interpolation, extension="EXTEND")
    tex.inputs["Image"].default_value = image
    links.new(uv.outputs["Attribute"], tex.inputs["Vector"])
    if number is not None:
        links.new(number, tex.inputs["Frame"])
    luma = new("ShaderNodeVectorMath", operation="DOT_PRODUCT")  # Y, the engine's Rec.709 weights
    links.new(tex.outputs["Color"], luma.inputs[0])
    luma.inputs[1].default_value = tuple(float(c) for c in LUMINANCE_REC709)
    tau = math("MULTIPLY", luma.outputs["Value"], 1.0 / peak, clamp=True)
    # the square's side (ldrm_addon.shell.dot_side): the cell open to tau ** ((1 + near) / k), opaque the rest;
    # near (ldrm_addon.shell.near_exponent, a face attribute, 0 where missing) corrects for close receivers
    near = new("GeometryNodeInputNamedAttribute", data_type="FLOAT")
    near.inputs["Name"].default_value = NEAR_ATTR
    per_cell = math("MULTIPLY_ADD", near.outputs["Attribute"], 1.0, 1.0)
    per_cell.node.name = per_cell.node.label = N_EXPONENT
    opened = math("POWER", tau, per_cell)
    opened.node.name = opened.node.label = N_OPEN
    side = math("SQRT", math("SUBTRACT", 1.0, opened))
    pivot = new("GeometryNodeInputNamedAttribute", data_type="FLOAT_VECTOR")
    pivot.inputs["Name"].default_value = PIVOT_ATTR
    scale = new("GeometryNodeScaleElements", domain="FACE")
    if "Scale Mode" in scale.inputs:  # 5.0+: a menu socket; 4.5: a node property
        scale.inputs["Scale Mode"].default_value = "Uniform"
    else:
        scale.scale_mode = "UNIFORM"
    # the cells of this evaluation: ldrm_level (ldrm_addon.shell.halftone_levels) 0 everywhere, 1 in renders,
    # 2 in the viewport (a mesh without the attribute reads 0: every cell everywhere)
    level = new("GeometryNodeInputNamedAttribute", data_type="INT")
    level.inputs["Name"].default_value = LEVEL_ATTR
    wanted = math("ADD", new("GeometryNodeIsViewport").outputs[0], 1.0)  # 1 render, 2 viewport
    here = math("COMPARE", level.outputs["Attribute"], wanted, 0.0)
    both = math("COMPARE", level.outputs["Attribute"], 0.0, 0.0)
    keep = new("GeometryNodeSeparateGeometry", domain="FACE")
    links.new(gin.outputs["Geometry"], keep.inputs["Geometry"])
    links.new(math("MAXIMUM", here, both), keep.inputs["Selection"])
    links.new(keep.outputs["Selection"], scale.inputs["Geometry"])
    links.new(side, scale.inputs["Scale"])
    links.new(pivot.outputs["Attribute"], scale.inputs["Center"])
    gout = new("NodeGroupOutput")
    links.new(scale.outputs["Geometry"], gout.inputs["Geometry"])
    set_exponent(tree, exponent)
