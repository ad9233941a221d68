"""A light's flame material, sequence image and rectangle (paper 5.6: flames drawn "into 2D textures and [...]
onto rectangles"): get-or-create data blocks owned by the light, rebuilt in place when their version is old.

The material (:func:`_build_material`) makes the flame as bright as the fire it is: ``Emission(sprite RGB x light
colour, k x light power) + Transparent(1 - occlusion x alpha)``. The radiance follows from the light
(:func:`radiance_per_watt`): its power and colour spread over the flame, so the fan radiates what a source of that
power and size does, far brighter than the wall it lights. Power, exposure, colour and colour temperature are read
by the material itself from the plane's parent, the light object (Object attributes ``parent.data.energy`` etc.:
no driver, so they follow live and animated changes with auto-run off); *Tint with Light Colour* off leaves the
sprite's colour as baked. Premultiplied alpha: the EXR's RGB is the emission as it is; a straight-alpha PNG's
colour is multiplied by its alpha first. With the default Occlusion 0 the emission is added over a fully
transparent surface, so no pixel of the flame darkens what is behind it; Occlusion 1 is the "over" operator.
"""

from __future__ import annotations

import math

import bpy
import numpy as np

from .. import compat
from ..node_groups import light_tree

OWNER_KEY = "ldrm_flame_light"       # on the material, image and mesh: the light they belong to
VERSION_KEY = "ldrm_version"
MATERIAL_VERSION = 4                 # of _build_material: a flame material of another version is rebuilt
# EEVEE needs a transparent render method for the sprite's alpha. 'BLENDED' composites it smoothly at any
# sample count and writes it to the film's alpha; 'DITHERED' converges only with many samples (measured on a
# 32 x 64 sprite, mean |alpha - sprite alpha|: blended 0.006 at 1 sample; dithered 0.20 at 1, 0.032 at 16).
# Blended surfaces are sorted per object (the fan's planes share an origin, so crossing planes composite in
# object order where both are partly transparent; with the default occlusion 0 the fan is purely additive and
# the order does not matter).
RENDER_METHOD = "BLENDED"
# What the material reads from the plane's parent, the light object (Object attributes, see _attribute).
LIGHT_COLOUR, LIGHT_POWER, LIGHT_EXPOSURE = "parent.data.color", "parent.data.energy", "parent.data.exposure"
LIGHT_TEMPERATURE, LIGHT_USE_TEMPERATURE = "parent.data.temperature", "parent.data.use_temperature"
SHOWN_KEY = "ldrm_planes_shown"          # on the material: planes' worth of sprite area seen on average
LUMINANCE_KEY = "ldrm_sprite_luminance"   # on the material: mean over the bake's frames of sum(lum(emission))
HEIGHT_KEY = "ldrm_sprite_height"         # on the material: the baked sprite's height in pixels
N_TEX, N_PREMUL, N_COLOUR, N_TINT, N_TINTED, N_EMIT = (
    "Flame Sprite", "Premultiply", "Light Colour", "Tint", "Tinted", "Flame Emission")
N_POWER, N_EXPOSURE, N_STOPS, N_WATTS, N_RADIANCE, N_STRENGTH = (
    "Light Power", "Light Exposure", "Exposure Scale", "Watts", "Radiance per Watt", "Strength")
N_SEE, N_TRANSP, N_ADD, N_OUT = "See Through", "Transparent", "Add", "Material Output"
N_TEMP, N_USE_TEMP, N_BLACKBODY, N_TEMP_MIX, N_LIGHT_RGB = (
    "Light Temperature", "Use Temperature", "Temperature Colour", "Temperature or White", "Light RGB")
NODES = (N_TEX, N_PREMUL, N_COLOUR, N_TINT, N_TINTED, N_EMIT, N_POWER, N_EXPOSURE, N_STOPS, N_WATTS, N_RADIANCE,
         N_STRENGTH, N_SEE, N_TRANSP, N_ADD, N_OUT, N_TEMP, N_USE_TEMP, N_BLACKBODY, N_TEMP_MIX, N_LIGHT_RGB)



def _owned(light, attr: str):
    """``light.ldrm_flame.<attr>`` if it belongs to ``light``, else None (node_groups/light_tree.owned)."""
    return light_tree.owned(light, attr, "ldrm_flame", OWNER_KEY)


def ensure_image(light, first_file: str, file_format: str) -> bpy.types.Image:
    """Get or create the light's flame sequence image, pointing at ``first_file``."""
    path = light_tree.blend_relative(first_file)
    img = _owned(light, "image")
    if img is None:
        img = bpy.data.images.load(first_file, check_existing=False)
        img.name = f"LDRM Flame {light.name}"
    img.filepath = path
    img.source = "SEQUENCE"
    img.colorspace_settings.name = "Linear Rec.709" if file_format == "exr" else "sRGB"
    # Channel packed: RGB and alpha are read as stored. The EXR's RGB is already premultiplied emission; the
    # material multiplies a straight PNG's colour by its alpha itself.
    img.alpha_mode = "CHANNEL_PACKED"
    img.reload()
    img[OWNER_KEY] = light.name
    light.ldrm_flame.image = img
    return img


def _node(tree, name, idname, location):
    return light_tree.node(tree, name, idname, location, label=True)


def _attribute(tree, name, path, location):
    """An Object attribute node reading ``path`` from the plane object: ``parent.data.<prop>`` is the light the
    fan belongs to (Cycles and EEVEE resolve the RNA path per object, animated values included; no driver)."""
    a = _node(tree, name, "ShaderNodeAttribute", location)
    a.attribute_type = "OBJECT"
    a.attribute_name = path
    return a


def _math(tree, name, operation, location, *values):
    m = _node(tree, name, "ShaderNodeMath", location)
    m.operation = operation
    for i, v in enumerate(values):
        if v is not None:
            m.inputs[i].default_value = v
    return m


def _build_material(mat) -> None:
    tree = mat.node_tree
    if tree.animation_data is not None:  # version 2's tint drivers: the light's colour is an attribute now
        for fc in list(tree.animation_data.drivers):
            tree.animation_data.drivers.remove(fc)
    tree.nodes.clear()
    links = tree.links
    tex = _node(tree, N_TEX, "ShaderNodeTexImage", (-900, 200))
    tex.interpolation = "Linear"
    tex.extension = "EXTEND"
    premul = _node(tree, N_PREMUL, "ShaderNodeVectorMath", (-600, 300))
    premul.operation = "MULTIPLY"
    colour = _attribute(tree, N_COLOUR, LIGHT_COLOUR, (-1100, 450))
    # The light's colour temperature (Blender multiplies its colour by the blackbody colour of unit luminance
    # when Use Temperature is on; the Blackbody node is that colour, measured within 0.005 in chromaticity)
    temp = _attribute(tree, N_TEMP, LIGHT_TEMPERATURE, (-1300, 700))
    use_temp = _attribute(tree, N_USE_TEMP, LIGHT_USE_TEMPERATURE, (-1300, 850))
    bb = _node(tree, N_BLACKBODY, "ShaderNodeBlackbody", (-1100, 700))
    mix = _node(tree, N_TEMP_MIX, "ShaderNodeMix", (-900, 700))
    mix.data_type = "RGBA"
    mix_a, mix_b = (next(x for x in mix.inputs if x.name == n and x.type == "RGBA") for n in ("A", "B"))
    mix_a.default_value = (1.0, 1.0, 1.0, 1.0)
    light_rgb = _node(tree, N_LIGHT_RGB, "ShaderNodeVectorMath", (-750, 500))
    light_rgb.operation = "MULTIPLY"
    tint = _node(tree, N_TINT, "ShaderNodeVectorMath", (-600, 500))
    tint.operation = "MULTIPLY_ADD"          # colour x t + (1 - t): t = 1 tints, t = 0 leaves the sprite
    tinted = _node(tree, N_TINTED, "ShaderNodeVectorMath", (-400, 350))
    tinted.operation = "MULTIPLY"
    power = _attribute(tree, N_POWER, LIGHT_POWER, (-900, -100))
    exposure = _attribute(tree, N_EXPOSURE, LIGHT_EXPOSURE, (-900, -250))
    stops = _math(tree, N_STOPS, "POWER", (-700, -250), 2.0, None)
    watts = _math(tree, N_WATTS, "MULTIPLY", (-550, -150))
    radiance = _math(tree, N_RADIANCE, "MULTIPLY", (-400, -150), None, 0.0)
    strength = _math(tree, N_STRENGTH, "MULTIPLY", (-250, -150), None, 1.0)
    emit = _node(tree, N_EMIT, "ShaderNodeEmission", (-100, 200))
    see = _math(tree, N_SEE, "MULTIPLY_ADD", (-400, -400), None, 0.0, 1.0)   # 1 - occlusion x alpha
    see.use_clamp = True
    transp = _node(tree, N_TRANSP, "ShaderNodeBsdfTransparent", (-100, -300))
    add = _node(tree, N_ADD, "ShaderNodeAddShader", (100, 0))
    out = _node(tree, N_OUT, "ShaderNodeOutputMaterial", (300, 0))
    out.target = "ALL"
    links.new(tex.outputs["Color"], premul.inputs[0])
    links.new(temp.outputs["Fac"], bb.inputs["Temperature"])
    links.new(bb.outputs["Color"], mix_b)
    links.new(use_temp.outputs["Fac"], mix.inputs["Factor"])
    links.new(colour.outputs["Vector"], light_rgb.inputs[0])
    links.new(next(x for x in mix.outputs if x.type == "RGBA"), light_rgb.inputs[1])
    links.new(light_rgb.outputs["Vector"], tint.inputs[0])
    links.new(premul.outputs["Vector"], tinted.inputs[0])
    links.new(tint.outputs["Vector"], tinted.inputs[1])
    links.new(tinted.outputs["Vector"], emit.inputs["Color"])
    links.new(exposure.outputs["Fac"], stops.inputs[1])
    links.new(power.outputs["Fac"], watts.inputs[0])
    links.new(stops.outputs["Value"], watts.inputs[1])
    links.new(watts.outputs["Value"], radiance.inputs[0])
    links.new(radiance.outputs["Value"], strength.inputs[0])
    links.new(strength.outputs["Value"], emit.inputs["Strength"])
    links.new(tex.outputs["Alpha"], see.inputs[0])
    links.new(see.outputs["Value"], transp.inputs["Color"])
    links.new(emit.outputs["Emission"], add.inputs[0])
    links.new(transp.outputs["BSDF"], add.inputs[1])
    links.new(add.outputs["Shader"], out.inputs["Surface"])
    mat[VERSION_KEY] = MATERIAL_VERSION


def ensure_material(light) -> bpy.types.Material:
    """Get or create (or upgrade in place) the light's flame material "LDRM Flame (<light>)"."""
    mat = _owned(light, "material")
    if mat is None:
        mat = bpy.data.materials.new(f"LDRM Flame ({light.name})")
        compat.material_tree(mat)
    if int(mat.get(VERSION_KEY, 0)) != MATERIAL_VERSION or any(n not in mat.node_tree.nodes for n in NODES):
        image = mat.node_tree.nodes[N_TEX].image if N_TEX in mat.node_tree.nodes else None
        _build_material(mat)
        mat.node_tree.nodes[N_TEX].image = image
    mat[OWNER_KEY] = light.name
    # Both sides show the flame; EEVEE blends the alpha; a shadow, if switched on, follows the alpha.
    mat.use_backface_culling = False
    mat.use_backface_culling_shadow = False
    mat.surface_render_method = RENDER_METHOD
    mat.use_transparency_overlap = True
    mat.use_transparent_shadow = True
    mat.cycles.emission_sampling = "NONE"  # scenery: the point light carries the flame's light
    mat.diffuse_color = (1.0, 0.45, 0.1, 0.6)  # solid-mode viewport colour
    light.ldrm_flame.material = mat
    return mat


def set_tint(mat, light) -> None:
    """The sprite's colour times the light's colour (Tint with Light Colour), or as baked. The colour is read
    by the material itself (an Object attribute, :func:`_attribute`), so it follows colour changes live and
    needs no driver."""
    t = 1.0 if light.ldrm_flame.tint_with_light else 0.0
    tint = mat.node_tree.nodes[N_TINT]
    tint.inputs[1].default_value = (t, t, t)
    tint.inputs[2].default_value = (1.0 - t,) * 3


def set_look(mat, light) -> None:
    """The settings the material reads from ``light.ldrm_flame``: tint, strength, occlusion and the radiance per
    watt of the fan's current size and plane count (:func:`radiance_per_watt`)."""
    s = light.ldrm_flame
    nodes = mat.node_tree.nodes
    set_tint(mat, light)
    nodes[N_STRENGTH].inputs[1].default_value = s.strength
    nodes[N_SEE].inputs[1].default_value = -s.occlusion
    lum = float(mat.get(LUMINANCE_KEY, 0.0))
    height_px = int(mat.get(HEIGHT_KEY, 0))
    shown = float(mat.get(SHOWN_KEY, 2.0 * s.planes / math.pi))
    nodes[N_RADIANCE].inputs[1].default_value = radiance_per_watt(lum, height_px, s.world_height, shown)


def radiance_per_watt(luminance_sum: float, height_px: int, world_height: float, shown: float) -> float:
    """Factor from (light power in W) x (sprite emission) to the radiance the fan shows.

    A source of power P radiates P / (4 pi) per steradian (Blender's convention: a point light of radius r seen
    directly has radiance P / (4 pi x pi r^2), its intensity over its visible disc). The flame has that
    intensity: its radiance L(x) = k P E(x) integrates over the sprite to P / (4 pi), so
    ``k = 1 / (4 pi x sum(lum E) x texel area)``, the sum the bake's mean per-frame ``luminance``. A fan of N
    planes 180/N degrees apart shows on average ``sum |cos| = 2N / pi`` planes' worth of area from the side,
    which the factor divides out (``shown``; 1 for a sprite that faces the camera), so the fan as a whole has
    the light's intensity from every azimuth."""
    if not luminance_sum > 0.0 or height_px <= 0:
        return 0.0
    texel = (world_height / height_px) ** 2
    return 1.0 / (4.0 * math.pi * luminance_sum * texel * max(shown, 1e-6))


def configure_material(mat, image, first: int, count: int, file_format: str, manifest: dict) -> None:
    """Point the material at the sequence: scene frame f shows file f for f in first..first+count-1 (held
    outside), as node_groups/projection.configure_projection maps the LDRM sequence. The bake's mean
    emission per frame (``luminance`` in the manifest) calibrates the radiance (:func:`radiance_per_watt`)."""
    tree = mat.node_tree
    tex = tree.nodes[N_TEX]
    tex.image = image
    iu = tex.image_user
    iu.frame_start = first
    iu.frame_duration = count
    iu.frame_offset = first - 1
    iu.use_cyclic = False
    iu.use_auto_refresh = True
    premul = tree.nodes[N_PREMUL]
    for link in list(premul.inputs[1].links):
        tree.links.remove(link)
    if file_format == "exr":
        premul.inputs[1].default_value = (1.0, 1.0, 1.0)
    else:
        tree.links.new(tex.outputs["Alpha"], premul.inputs[1])
    lum = [float(e.get("luminance", 0.0)) for e in manifest.get("files", [])]
    mat[LUMINANCE_KEY] = float(np.mean(lum)) if lum else 0.0
    mat[HEIGHT_KEY] = int(manifest["parameters"]["height"])


def _quad(light, aspect: float, source_y: float):
    s = light.ldrm_flame
    h = s.world_height
    w = h * aspect
    z0 = s.offset - source_y * h  # the sprite's heat source (source_y up its height) sits at the offset
    return [(-0.5 * w, 0.0, z0), (0.5 * w, 0.0, z0), (0.5 * w, 0.0, z0 + h), (-0.5 * w, 0.0, z0 + h)]


def ensure_mesh(light, aspect: float | None = None, source_y: float | None = None) -> bpy.types.Mesh:
    """Get or create the light's flame rectangle (in the plane y = 0, facing -Y, UV (0, 0) bottom left, so the
    image's top, where flames rise, is up); rebuilt from the light's settings each time. ``aspect`` (width /
    height) and ``source_y`` are the baked sprite's; by default those the mesh was last built with."""
    me = _owned(light, "mesh")
    if me is None:
        me = bpy.data.meshes.new(f"LDRM Flame ({light.name})")
    aspect = float(me.get("ldrm_aspect", 0.5) if aspect is None else aspect)
    source_y = float(me.get("ldrm_source_y", 0.0) if source_y is None else source_y)
    me.clear_geometry()
    me.from_pydata(_quad(light, aspect, source_y), [], [(0, 1, 2, 3)])
    uv = me.uv_layers.new(name="UVMap")
    uv.data.foreach_set("uv", [0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0])
    me.update()
    me["ldrm_aspect"], me["ldrm_source_y"] = aspect, source_y
    me[OWNER_KEY] = light.name
    mat = light.ldrm_flame.material
    if mat is not None and (len(me.materials) != 1 or me.materials[0] != mat):
        me.materials.clear()
        me.materials.append(mat)
    light.ldrm_flame.mesh = me
    return me


