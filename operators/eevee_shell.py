"""EEVEE's default LDRM path: one EEVEE-only point light inside a cube whose transparent shadow is the map.

``ldrm_addon/shell.py`` explains the idea (the paper's box around the light, built literally). Per LDRM light:

* a *twin* point light (EEVEE only: its light node tree's strength is 0, so Cycles adds nothing for it, the same
  trick as the spot cluster) with the point light's shadow settings, keyed per frame to ``power x peak`` in the
  map's mean colour; jittered soft shadows with no over-blur, because the filtered soft shadow darkens partial
  transparency (measured: 50 % transmission showed as 32 % filtered, 49 % jittered) and jitter measured no dearer
  here (8 lights: 3.54x a plain light with it, 3.69x without, one run);
* a *shell* cube of six UV-mapped quads around it, seen only by shadows, whose EEVEE material passes
  ``Y(map) / peak`` through the same image (and image user: frame mapping) the light tree plays. Its Cycles
  output is a plain Transparent BSDF, so Cycles renders exactly as without it;
* shadow linking: every twin ignores the other lights' shells (EEVEE honours blocker collections; measured).

Both objects are parented to every object using the light, so they turn and dance with it, and live in the
light's EEVEE collection under "LDRM Helpers", like the spots. ``operators/eevee.py`` owns the common part
(influence factors, collection, keys, toggling) and calls :func:`build` and :func:`relink_shadows`.
"""

from __future__ import annotations

import os

import bpy
import numpy as np

from .. import compat
from ..ldrm_addon.cubemap import CubeLayout
from ..ldrm_addon.errors import BakeIOError
from ..ldrm_addon.imageio import read_image
from ..ldrm_addon.shell import LUMA, ShellLevels, shell_levels, shell_mesh
from ..node_groups import projection

SHELL_TAG = "ldrm_eevee_shell"   # on managed twin / shell objects and their data: "twin" or "shell"
LINK_TAG = "ldrm_shadow_link"     # on the blocker collections made here
# Shell half-size: about 5 light radii (a jittered shadow origin must stay well inside the cube: the pattern
# blurs by about radius / half-size, 11 degrees at 5x), but short of the nearest surface around the light (what is
# inside the cube is lit unpatterned), never under 1.2 radii, twice the shadow clip start or 5 cm.
SHELL_PER_RADIUS = 5.0
SHELL_MIN_RADII = 1.2
SHELL_MIN = 0.05
SHELL_MAX = 1.0
CORNER = 3.0 ** 0.5  # a cube corner is this far out per unit half-size


def _nearest_surface(scene, users) -> float:
    """Distance from the light to the nearest rendered surface, along 26 rays (faces, edges, corners), from
    every object using the light; what is parented to the light (a torch's handle, the flame fan) is skipped."""
    import mathutils

    skip = set()
    for u in users:
        skip.add(u)
        skip.update(u.children_recursive)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    rays = [mathutils.Vector((x, y, z)).normalized() for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)
            if (x, y, z) != (0, 0, 0)]
    best = float("inf")
    for u in users:
        origin = u.matrix_world.translation.copy()
        for d in rays:
            o, travelled = origin, 0.0
            for _ in range(8):  # step past skipped objects
                hit, loc, _, _, obj, _ = scene.ray_cast(depsgraph, o, d, distance=SHELL_MAX * CORNER * 2)
                if not hit:
                    break
                travelled += (loc - o).length
                obj = getattr(obj, "original", obj)
                if obj not in skip and not obj.hide_render and SHELL_TAG not in obj:
                    best = min(best, travelled)
                    break
                o = loc + d * 1e-4
    return best


def half_size(light, scene=None, users=()) -> float:
    """The shell's half-size in metres (light-local), from the light's radius, its shadow clip start and the
    nearest surface around it."""
    r = light.shadow_soft_size
    want = SHELL_PER_RADIUS * r
    if scene is not None and users:
        want = min(want, 0.9 * _nearest_surface(scene, users) / CORNER)
    want = max(want, SHELL_MIN_RADII * r, 2.0 * light.shadow_buffer_clip_start, SHELL_MIN)
    return float(min(want, SHELL_MAX))


def levels(plan: list[tuple[int, str]], layout: CubeLayout) -> ShellLevels:
    """:func:`ldrm_addon.shell.shell_levels` of the files the light plays (each file read once)."""
    cache: dict[str, np.ndarray] = {}
    for _, path in plan:
        if path not in cache:
            if not os.path.isfile(path):
                raise BakeIOError(f"the map file {path} is missing; re-bake the light")
            cache[path] = read_image(path)[..., :3]
    paths = [p for _, p in plan]
    unique = list(dict.fromkeys(paths))
    lv = shell_levels(np.stack([cache[p] for p in unique]), layout)
    index = {p: i for i, p in enumerate(unique)}
    return ShellLevels(lv.peak, lv.colour[[index[p] for p in paths]])


def _shell_mesh_data(light, layout: CubeLayout, half: float) -> bpy.types.Mesh:
    name = f"LDRM Shell {light.name}"
    me = bpy.data.meshes.new(name)
    v, f, uv = shell_mesh(layout)
    me.from_pydata([tuple(p) for p in v * half], [], [tuple(int(i) for i in q) for q in f])
    layer = me.uv_layers.new(name="UVMap")
    for poly in me.polygons:
        for li in poly.loop_indices:
            layer.data[li].uv = tuple(uv[me.loops[li].vertex_index])
    me[SHELL_TAG] = "shell"
    return me


def _material(light, peak: float) -> bpy.types.Material:
    """Get or (re)build the shell's material: EEVEE output = mix(opaque, transparent, Y(map) / peak); Cycles
    output = Transparent BSDF (Cycles sees through it). The Image Texture copies the light tree's image and
    frame mapping, so both engines play the same file on every frame."""
    name = f"LDRM Shell {light.name}"
    mat = bpy.data.materials.get(name)
    if mat is None or mat.get(SHELL_TAG) != light.name:
        mat = bpy.data.materials.new(name)
        mat[SHELL_TAG] = light.name
    tree = compat.material_tree(mat)
    tree.nodes.clear()
    src = light.ldrm.projection.nodes[projection.N_MAP]
    tex = tree.nodes.new("ShaderNodeTexImage")  # reads the mesh's UV map: the atlas lookup (shell.py)
    tex.name = projection.N_MAP
    tex.location = (-700, 0)
    tex.image, tex.interpolation, tex.extension = src.image, src.interpolation, src.extension
    for attr in ("frame_start", "frame_duration", "frame_offset", "use_cyclic", "use_auto_refresh"):
        setattr(tex.image_user, attr, getattr(src.image_user, attr))
    luma = tree.nodes.new("ShaderNodeVectorMath")  # Y = the engine's Rec.709 weights (ldrm_addon.shell.LUMA)
    luma.operation = "DOT_PRODUCT"
    luma.inputs[1].default_value = tuple(float(c) for c in LUMA)
    luma.location = (-450, 0)
    tree.links.new(tex.outputs["Color"], luma.inputs[0])
    tau = tree.nodes.new("ShaderNodeMath")
    tau.operation, tau.use_clamp = "MULTIPLY", True
    tau.inputs[1].default_value = 1.0 / peak
    tau.location = (-250, 0)
    tree.links.new(luma.outputs["Value"], tau.inputs[0])
    opaque = tree.nodes.new("ShaderNodeBsdfDiffuse")
    opaque.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    clear = tree.nodes.new("ShaderNodeBsdfTransparent")
    mix = tree.nodes.new("ShaderNodeMixShader")
    mix.location = (0, 0)
    tree.links.new(tau.outputs[0], mix.inputs[0])
    tree.links.new(opaque.outputs[0], mix.inputs[1])
    tree.links.new(clear.outputs[0], mix.inputs[2])
    out_e = tree.nodes.new("ShaderNodeOutputMaterial")
    out_e.target, out_e.location = "EEVEE", (250, 100)
    tree.links.new(mix.outputs[0], out_e.inputs["Surface"])
    cycles_clear = tree.nodes.new("ShaderNodeBsdfTransparent")
    out_c = tree.nodes.new("ShaderNodeOutputMaterial")
    out_c.target, out_c.location = "CYCLES", (250, -150)
    tree.links.new(cycles_clear.outputs[0], out_c.inputs["Surface"])
    mat.use_transparent_shadow = True
    mat.surface_render_method = "DITHERED"
    return mat


def build(light, scene, coll, users: list, frames: list[int], rgb: np.ndarray, layout: CubeLayout,
          lv: ShellLevels, copy_settings) -> list:
    """Make the twin light and the shell for every object in ``users``; ``rgb`` (frames, 3) is the twin's
    power per frame in light units (energy x colour). Returns the twin light data (for keying by the caller)."""
    from ..ldrm_addon.cluster import energy_and_colour

    e, c = energy_and_colour(rgb)
    twin = bpy.data.lights.new(f"LDRM EEVEE {light.name}", "POINT")
    twin[SHELL_TAG] = "twin"
    twin.energy, twin.color = float(e[0]), tuple(c[0])
    copy_settings(twin)
    tree = compat.ensure_light_tree(twin)  # strength 0 in the node tree: Cycles adds nothing for the twin
    emit = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission"), None) or tree.nodes.new(
        "ShaderNodeEmission")
    emit.inputs["Strength"].default_value = 0.0
    compat.set_light_tree_enabled(twin, True, emit.outputs["Emission"])
    if len(frames) > 1:
        fr = np.asarray(frames, dtype=np.float64)
        action = bpy.data.actions.new(f"LDRM EEVEE {light.name}")
        compat.write_keys(twin, "energy", 0, fr, e, "CONSTANT", group="LDRM EEVEE", action=action)
        for ch in range(3):
            compat.write_keys(twin, "color", ch, fr, c[:, ch], "CONSTANT", group="LDRM EEVEE", action=action)
    mesh = _shell_mesh_data(light, layout, half_size(light, scene, users))
    mesh.materials.append(_material(light, lv.peak))
    for parent in users:
        t = bpy.data.objects.new(f"LDRM EEVEE {parent.name}", twin)
        s = bpy.data.objects.new(f"LDRM Shell {parent.name}", mesh)
        for o, kind in ((t, "twin"), (s, "shell")):
            o[SHELL_TAG] = kind
            coll.objects.link(o)
            o.parent = parent
            o.hide_select = True
        # the shell is there for shadows only: no camera, reflection or refraction ray sees it
        s.visible_camera = s.visible_diffuse = s.visible_glossy = False
        s.visible_transmission = s.visible_volume_scatter = False
        s.display_type = "WIRE"
    return [twin]


def sync_twin(twin, light) -> None:
    """The twin's own shadow settings on top of the point light's (see the module docstring)."""
    twin.use_shadow = True
    twin.use_shadow_jitter = True
    twin.shadow_jitter_overblur = 0.0


def managed(coll) -> list:
    """The twin and shell objects in ``coll``."""
    return [o for o in coll.objects if SHELL_TAG in o] if coll is not None else []


def remove(coll) -> None:
    """Delete the twins and shells in ``coll`` with their data, actions, materials and blocker collections."""
    datas, actions, mats = set(), set(), set()
    for o in managed(coll):
        datas.add(o.data)
        links = o.light_linking.blocker_collection if o.type == "LIGHT" else None
        bpy.data.objects.remove(o)
        if links is not None and links.get(LINK_TAG) and links.users == 0:
            bpy.data.collections.remove(links)
    for d in datas:
        if isinstance(d, bpy.types.Light) and d.animation_data is not None and d.animation_data.action:
            actions.add(d.animation_data.action)
        if isinstance(d, bpy.types.Mesh):
            mats.update(m for m in d.materials if m is not None)
        if d.users == 0:
            (bpy.data.lights if isinstance(d, bpy.types.Light) else bpy.data.meshes).remove(d)
    for a in actions:
        if a.users == 0:
            bpy.data.actions.remove(a)
    for m in mats:
        if m.users == 0:
            bpy.data.materials.remove(m)


def relink_shadows() -> None:
    """Every twin ignores every other light's shell (shadow linking): a torch's cube must not print its
    pattern into a neighbour's light. Rebuilt whenever a shell is made or removed."""
    shells = [o for o in bpy.data.objects if o.get(SHELL_TAG) == "shell"]
    for t in (o for o in bpy.data.objects if o.get(SHELL_TAG) == "twin"):
        foreign = [s for s in shells if s.parent is not t.parent]
        coll = t.light_linking.blocker_collection
        if not foreign:
            if coll is not None and coll.get(LINK_TAG):
                t.light_linking.blocker_collection = None
                if coll.users == 0:
                    bpy.data.collections.remove(coll)
            continue
        if coll is None or not coll.get(LINK_TAG):
            coll = bpy.data.collections.new(f"LDRM Shadow Links {t.name}")
            coll[LINK_TAG] = True
            t.light_linking.blocker_collection = coll
        for o in list(coll.objects):
            if o not in foreign:
                coll.objects.unlink(o)
        for s in foreign:
            if s.name not in coll.objects:
                coll.objects.link(s)
        for item in coll.collection_objects:
            item.light_linking.link_state = "EXCLUDE"
