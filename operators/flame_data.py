"""The Blender data of a light's flame: its folder, sequence image, material, rectangle, fan of planes, the
coupling of the light's power to the flame, and the live updates from ``light.ldrm_flame`` (paper 5, 5.6).

The paper draws its flames "into 2D textures and [...] onto rectangles in a fan like structure to give the torch
a 3D look" while the LDRM does the lighting. Here:

* :func:`build_fan` gives every object that uses the light N planes, children of the light object, each turned
  180/N degrees about the world vertical from the last, all showing one mesh (one rectangle) with one material
  per light that plays the sequence. Everything is get-or-create: re-running replaces the fan, never
  duplicates it.
* The material (:func:`_build_material`) makes the flame as bright as the fire it is: ``Emission(sprite RGB x
  light colour, k x light power) + Transparent(1 - occlusion x alpha)``. The radiance follows from the light
  (:func:`radiance_per_watt`): its power and colour spread over the flame, so the fan radiates what a source of
  that power and size does, far brighter than the wall it lights. Power, exposure, colour and colour
  temperature are read by the material itself from the plane's parent, the light object (Object attributes
  ``parent.data.energy`` etc.: no driver, so they follow live and animated changes, e.g. the coupling keys,
  with auto-run off); *Tint with Light Colour* off leaves the sprite's colour as baked.
* Premultiplied alpha: the EXR's RGB is the emission as it is (the image is read channel-packed, so Blender
  neither divides nor multiplies by alpha); a straight-alpha PNG's colour is multiplied by its alpha first. With
  the default Occlusion 0 the emission is added over a fully transparent surface: a clean flame only adds
  light, so no pixel of it darkens what is behind (no dark rim where alpha runs ahead of the emission).
  Occlusion 1 is the "over" operator, the sprite hiding what is behind by its alpha (a sooty flame).
* *Face Camera* (default): the fan is one plane that a Locked Track constraint turns about the vertical to the
  scene camera, so no azimuth shows a seam or mirrored copies (:func:`build_fan`). The fan holds the light's
  rest position while the light's dancing shadows move it (:func:`hold_at_rest`): the flame stays on its fuel.
* The fan is scenery, not a light: it casts no shadow by default (``visible_shadow``, for Cycles and EEVEE),
  diffuse and volume rays do not see it and Cycles does not sample it as an emitter (the point light already
  carries the flame's light; the fan lighting the scene too would count it twice). Camera, glossy and
  transmission rays see it, so it shows in mirrors and through glass.
* Coupling (:func:`apply_coupling`): the light's Power is keyed from the bake's per-frame flame power, so the
  light flickers in step with the flame you see. The LDRM map is energy-normalised (each frame's mean radiance
  is the light's power), so keying Power scales the LDRM's overall level too, in Cycles through the light tree
  and in EEVEE through the spot cluster (re-fitted here when the light has one); the engine's own ``flicker``
  parameter stays as it is. Keyframes, not drivers: they survive files opened with auto-run off.

Nothing here imports the operator (``operators/flame.py``) or the settings (``operators/flame_properties.py``):
the settings' update callbacks call into this module directly.
"""

from __future__ import annotations

import math
import os

import bpy
import numpy as np

from ..ldrm_addon.bake import frame_file, load_manifest
from ..ldrm_addon.errors import BakeIOError, LdrmError, ParameterError
from ..ldrm_addon.flame import PATTERN_EXR, PATTERN_PNG
from ..node_groups import light_tree
from .. import compat
from ..ldrm_addon import naming
from .common import _raw_folder, absolute_folder, light_users, link_helper_collection

COLLECTION = "LDRM Flames"
PLANE_TAG = "ldrm_flame_plane"       # custom property on managed plane objects: the plane's index in its fan
COLLECTION_TAG = "ldrm_flames"
OWNER_KEY = "ldrm_flame_light"       # on the material, image and mesh: the light they belong to
ACTION_TAG = "ldrm_flame_action"
VERSION_KEY = "ldrm_version"
MATERIAL_VERSION = 4                 # 2: the Light Colour tint; 3: radiance from the light, additive;
                                     # 4: the light's colour temperature
GROUP = "LDRM Flame Coupling"        # F-curve group of the coupling keys
# EEVEE 5.0 needs a transparent render method for the sprite's alpha. 'BLENDED' composites it smoothly at any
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
FACE_CAMERA = "LDRM Face Camera"          # the constraint that turns a camera-facing sprite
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


# ----- where the frames go ------------------------------------------------------------------------------------

def _raw_flame_folder(light) -> str:
    return light.ldrm_flame.directory or naming.default_light_folder(light.name, "_flame")


def _abs(raw: str) -> str:
    return os.path.normcase(os.path.normpath(bpy.path.abspath(raw)))


def flame_folder(light) -> str:
    """Absolute flame folder of ``light``: its Flame Folder, or //ldrm/<light name>_flame/."""
    raw = _raw_flame_folder(light)
    path = absolute_folder(raw, "the flame frames go", "Flame Folder")
    key = os.path.normcase(path)
    for other in bpy.data.lights:
        if getattr(other, "ldrm", None) is None:
            continue
        # A bake replaces its whole folder, so it must never share one with an LDRM map (this light's included).
        if (other == light or other.ldrm.enabled) and _abs(_raw_folder(other)) == key:
            raise BakeIOError(f"the flame of '{light.name}' would bake into the LDRM folder of '{other.name}' "
                              f"({raw}); give the flame its own Flame Folder")
        if other != light and other.ldrm_flame.enabled and _abs(_raw_flame_folder(other)) == key:
            raise BakeIOError(f"the flames of '{light.name}' and '{other.name}' would bake into the same folder "
                              f"{raw}; rename one of the lights or give one its own Flame Folder")
    return path


def baked_manifest(light) -> dict | None:
    """The manifest of the light's last flame bake, or None (no bake, or the folder cannot be resolved)."""
    try:
        return load_manifest(flame_folder(light))
    except LdrmError:
        return None


# ----- owned data blocks --------------------------------------------------------------------------------------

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


# ----- the fan ------------------------------------------------------------------------------------------------

def _collection(scene) -> bpy.types.Collection:
    coll = next((c for c in bpy.data.collections if c.get(COLLECTION_TAG)), None)
    if coll is None:
        coll = bpy.data.collections.new(COLLECTION)
        coll[COLLECTION_TAG] = True
    if scene is not None and not any(coll.name in c.children for c in scene.collection.children_recursive):
        link_helper_collection(scene, coll)  # under "LDRM Helpers", unless the artist put it somewhere
    return coll


def fan_planes(obj) -> list:
    """The managed flame planes of ``obj``, in index order."""
    return sorted((c for c in obj.children if PLANE_TAG in c), key=lambda c: int(c[PLANE_TAG]))


def _set_plane_state(plane, s) -> None:
    plane.visible_shadow = s.cast_shadow
    plane.visible_diffuse = False          # scenery, not a light: see the module docstring
    plane.visible_volume_scatter = False
    plane.hide_probe_volume = True         # nor baked into EEVEE's irradiance volumes
    plane.hide_render = plane.hide_viewport = not s.enabled


def build_fan(obj, scene=None, planes: int | None = None) -> list:
    """Get or create the fan of ``obj`` (a light object): ``planes`` (default: the light's setting) children
    "<obj> Flame k" in the "LDRM Flames" collection, showing the light's flame mesh, turned k x 180/N degrees
    about the world vertical and upright whatever the lamp's rotation when built. Surplus planes are removed.
    With *Face Camera* (and a scene camera) the fan is one plane that turns about the vertical to face the
    camera (a Locked Track constraint, no driver): the same flame from every azimuth, with no seam where
    planes cross and no mirrored copies of the sprite (measured in ``tests/blender/test_flame_azimuth.py``).
    The light's flame material and mesh must exist (a bake makes them). Returns the planes."""
    light = obj.data
    s = light.ldrm_flame
    scene = scene or bpy.context.scene
    camera = scene.camera if scene is not None and s.face_camera else None
    n = 1 if camera is not None else int(s.planes if planes is None else planes)
    if not 1 <= n <= 1024:
        raise ParameterError(f"a fan needs 1 to 1024 planes, got {n}")
    me = s.mesh if s.mesh is not None else ensure_mesh(light)
    coll = _collection(scene)
    existing = fan_planes(obj)
    for extra in existing[n:]:
        bpy.data.objects.remove(extra)
    by_index = {int(p[PLANE_TAG]): p for p in existing[:n]}
    import mathutils

    # Undo the lamp's world rotation and scale, so the fan stands upright at unit size on the light.
    m = obj.matrix_world.to_3x3()
    inv = m.inverted_safe().to_4x4() if abs(m.determinant()) > 1e-12 else mathutils.Matrix.Identity(4)
    out = []
    for k in range(n):
        plane = by_index.get(k)
        if plane is None or plane.data is None or plane.type != "MESH":
            if plane is not None:
                bpy.data.objects.remove(plane)
            plane = bpy.data.objects.new(f"{obj.name} Flame {k}", me)
            plane[PLANE_TAG] = k
        plane.name = f"{obj.name} Flame {k}"
        plane.data = me
        if plane.name not in coll.objects:
            coll.objects.link(plane)
        plane.parent = obj
        plane.matrix_parent_inverse = mathutils.Matrix.Identity(4)
        plane.matrix_basis = inv @ mathutils.Matrix.Rotation(math.pi * k / n, 4, "Z")
        plane.hide_select = True
        _set_plane_state(plane, s)
        _face(plane, camera)
        out.append(plane)
    hold_at_rest(obj, out)
    mat = s.material
    if mat is not None:
        mat[SHOWN_KEY] = 1.0 if camera is not None else 2.0 * n / math.pi
        if all(nd in mat.node_tree.nodes for nd in NODES):
            set_look(mat, light)
    return out


def _face(plane, camera) -> None:
    """Turn ``plane`` about its vertical (Z) so its front (-Y) faces ``camera``, or stop turning it (None)."""
    c = plane.constraints.get(FACE_CAMERA)
    if camera is None:
        if c is not None:
            plane.constraints.remove(c)
        return
    if c is None or c.type != "LOCKED_TRACK":
        if c is not None:
            plane.constraints.remove(c)
        c = plane.constraints.new("LOCKED_TRACK")
        c.name = FACE_CAMERA
    c.target = camera
    c.track_axis = "TRACK_NEGATIVE_Y"
    c.lock_axis = "LOCK_Z"


REST_GROUP = "LDRM Flame Rest"
REST_TAG = "ldrm_flame_rest_action"


def _delta_path(obj) -> tuple[np.ndarray, np.ndarray]:
    """(frames, (n, 3) delta location) of ``obj``: its keyed frames (the dancing shadows' keys) or, unkeyed,
    one row with its static delta location."""
    curves = [compat.find_fcurve(obj, "delta_location", i) for i in range(3)]
    frames = sorted({kp.co.x for fc in curves if fc is not None for kp in fc.keyframe_points})
    if not frames:
        return np.zeros(0), np.array([tuple(obj.delta_location)], dtype=np.float64)
    d = np.array([[fc.evaluate(f) if fc is not None else obj.delta_location[i] for i, fc in enumerate(curves)]
                  for f in frames], dtype=np.float64)
    return np.array(frames, dtype=np.float64), d


def hold_at_rest(obj, planes) -> None:
    """Keep the fan at the light's rest position: the flame stays on what it burns from (the torch handle, the
    wick, the logs) while the light itself wanders for its dancing shadows (paper 5.2: the jitter stands for the
    flame's light moving about inside it, not for the flame leaving its fuel).

    The dancing shadows are keys on the light object's delta location; each plane gets the opposite keys on its
    own delta location (turned into the plane's parent space, the light's rotation and scale undone), so the
    two cancel. Keyframes, not drivers; written whenever the fan is built, so bake the flame again after
    changing the dancing shadows."""
    frames, d = _delta_path(obj)
    m = obj.matrix_world.to_3x3()
    inv = np.array(m.inverted_safe()) if abs(m.determinant()) > 1e-12 else np.eye(3)
    # the light's delta moves it in its parent's space; the planes' delta moves them in the light's
    up = np.array((obj.parent.matrix_world @ obj.matrix_parent_inverse).to_3x3()) if obj.parent else np.eye(3)
    back = -(d @ (inv @ up).T)
    for plane in planes:
        compat.remove_keys(plane, "delta_location", tag=REST_TAG)
        if len(frames):
            for axis in range(3):
                compat.write_keys(plane, "delta_location", axis, frames, back[:, axis], "LINEAR", group=REST_GROUP,
                                  tag=REST_TAG)
        plane.delta_location = tuple(back[0])


def remove_fan(obj) -> int:
    """Delete ``obj``'s flame planes; returns how many."""
    planes = fan_planes(obj)
    for p in planes:
        bpy.data.objects.remove(p)
    return len(planes)


# ----- coupling: the light's power follows the flame -------------------------------------------------------------

def flame_power_curve(manifest: dict) -> tuple[np.ndarray, np.ndarray]:
    """(frames, flame power) of a flame bake's manifest, in frame order."""
    files = sorted(manifest.get("files", []), key=lambda e: int(e["frame"]))
    if not files or any("flame_power" not in e for e in files):
        raise BakeIOError("the flame bake's manifest has no per-frame flame power; bake the flame again")
    return (np.array([int(e["frame"]) for e in files], dtype=np.float64),
            np.array([float(e["flame_power"]) for e in files], dtype=np.float64))


COUPLING_SWING = 0.25  # relative power change per standard deviation of flame power, at depth 1


def coupled_energy(rest: float, depth: float, power) -> np.ndarray:
    """``rest x clip(1 + depth x 0.25 x (power - mean) / std, 0, 2)``: the light follows the flame's *fluctuation*.

    A flame's total heat varies only by a few per cent from frame to frame, so following ``power / mean`` would
    leave the light almost steady; standardising makes depth 1 swing the light by 25 % per standard deviation of
    the flame power, in step with the flame you see. A steady (or dark) flame keeps the rest power.
    """
    power = np.asarray(power, dtype=np.float64)
    std = float(power.std()) if power.size else 0.0
    if not std > 1e-12 * max(1.0, float(np.abs(power).max(initial=0.0))):
        return np.full(power.shape, float(rest))
    z = (power - power.mean()) / std
    return rest * np.clip(1.0 + depth * COUPLING_SWING * z, 0.0, 2.0)


def _remove_energy_curve(light) -> None:
    compat.remove_keys(light, "energy", tag=ACTION_TAG)  # our own action, once empty, is removed


def apply_coupling(light, manifest: dict) -> int:
    """Key ``light.energy`` from the bake's flame power (LINEAR keys, one per baked frame); returns the key count.

    The base power is stored the first time (``rest_energy``), so running again replaces the keys without
    compounding. Any other animation of the light's Power is replaced.
    """
    s = light.ldrm_flame
    frames, power = flame_power_curve(manifest)
    if not s.coupled:
        _syncing.add(light.name)
        try:
            s.rest_energy = light.energy
        finally:
            _syncing.discard(light.name)
        s.coupled = True
    energy = coupled_energy(s.rest_energy, s.coupling_depth, power)
    _remove_energy_curve(light)
    compat.write_keys(light, "energy", 0, frames, energy, "LINEAR", group=GROUP, tag=ACTION_TAG)
    return len(frames)


def remove_coupling(light) -> bool:
    """Remove the coupling keys and put the base power back; False if the light was not coupled."""
    s = light.ldrm_flame
    if not s.coupled:
        return False
    _remove_energy_curve(light)
    light.energy = s.rest_energy
    s.coupled = False
    return True


def _refresh_eevee(light, scene) -> None:
    """The EEVEE helpers are keyed from the light's (animated) power: re-make them if the light has them."""
    from . import eevee

    users = light_users(light)
    if scene is not None and users and getattr(light.ldrm, "eevee_active", False):
        eevee.refresh(light, scene)


def sync_coupling(light, manifest: dict | None = None) -> None:
    """Make the light's Power keys match its coupling settings and flame bake."""
    s = light.ldrm_flame
    if not s.couple_intensity:
        remove_coupling(light)
        return
    manifest = manifest if manifest is not None else baked_manifest(light)
    if manifest is not None:
        apply_coupling(light, manifest)


# ----- live updates from the settings (flame_properties callbacks) ----------------------------------------------

def on_enabled(light, scene) -> None:
    for obj in light_users(light):
        for p in fan_planes(obj):
            p.hide_render = p.hide_viewport = not light.ldrm_flame.enabled


def on_shadow(light, scene) -> None:
    for obj in light_users(light):
        for p in fan_planes(obj):
            p.visible_shadow = light.ldrm_flame.cast_shadow


def on_look(light, scene) -> None:
    """Strength, tint or occlusion changed: the material reads them (no re-bake)."""
    mat = light.ldrm_flame.material
    if mat is not None and all(n in mat.node_tree.nodes for n in NODES):
        set_look(mat, light)


def on_geometry(light, scene) -> None:
    if light.ldrm_flame.mesh is not None:
        ensure_mesh(light)
    on_look(light, scene)  # the radiance per watt follows the sprite's size in the scene


def on_planes(light, scene) -> None:
    if light.ldrm_flame.mesh is None:
        return
    for obj in light_users(light):
        if fan_planes(obj):
            build_fan(obj, scene)
    on_look(light, scene)  # the radiance per watt divides by the plane count


_syncing: set = set()  # lights whose coupling is being written (apply_coupling sets rest_energy, which calls back)


def on_coupling(light, scene) -> None:
    s = light.ldrm_flame
    if light.name in _syncing or not (s.couple_intensity or s.coupled):
        return
    _syncing.add(light.name)
    try:
        sync_coupling(light)  # nothing baked yet: nothing to key (the bake couples)
    finally:
        _syncing.discard(light.name)


# ----- showing a bake ------------------------------------------------------------------------------------

def show_flame(obj, scene, folder: str, manifest: dict, file_format: str) -> dict:
    """Point the light's flame material at the bake in ``folder`` and build the fan of every object using the
    light, then sync the coupling keys. Returns a summary."""
    light = obj.data
    s = light.ldrm_flame
    first, last = int(manifest["frames"]["first"]), int(manifest["frames"]["last"])
    pattern = manifest.get("file_pattern") or (PATTERN_EXR if file_format == "exr" else PATTERN_PNG)
    p = manifest["parameters"]
    mat = ensure_material(light)
    img = ensure_image(light, os.path.join(folder, frame_file(pattern, first)), file_format)
    configure_material(mat, img, first, last - first + 1, file_format, manifest)
    ensure_mesh(light, aspect=p["width"] / p["height"], source_y=p["source_y"])
    set_look(mat, light)
    s.enabled = True
    s.baked_first, s.baked_last = first, last
    planes = []
    for user in light_users(light):
        if scene is None or user.name in scene.objects or user is obj:
            planes += build_fan(user, scene)
    was_coupled = s.coupled
    sync_coupling(light, manifest)
    if s.coupled or was_coupled:
        _refresh_eevee(light, scene)
    return {"light": light.name, "planes": len(planes), "frames": last - first + 1, "folder": folder,
            "coupled": s.coupled}
