"""EEVEE's default LDRM path: one EEVEE-only point light inside a cube whose shadow is the map.

``ldrm_addon/shell.py`` explains the idea (the paper's box around the light, built literally). Per LDRM light:

* a *twin* point light (EEVEE only: its light node tree's strength is 0, so Cycles adds nothing for it, the same
  trick as the spot cluster) with the point light's shadow settings, keyed per frame to ``power x peak`` in the
  map's mean colour. Under the transparent shell: jittered soft shadows with no over-blur, because the filtered
  soft shadow darkens partial transparency (measured: 50 % transmission showed as 32 % filtered, 49 % jittered)
  and jitter measured no dearer there (8 lights: 3.54x a plain light with it, 3.69x without, one run). Under the
  halftone: filtered soft shadows (jitter would redraw every page every sample), the cells opened for EEVEE's
  response (``ldrm_addon.shell.halftone_exponent``);
* a *shell* cube around it, seen only by shadows. For a hard light (``uses_halftone`` false: radius under a
  tenth of the shell's half-size) six UV-mapped quads whose EEVEE material passes ``Y(map) / peak`` through the
  same image (and image user: frame mapping) the light tree plays. For a soft light an opaque *halftone*: every
  face split into cells, each an opaque square sized per frame from the same image by a geometry nodes modifier
  (node_groups/halftone.py), under a twin with filtered soft shadows, so EEVEE draws its shadow pages once a
  frame instead of every sample (8 lights of 6 cm: 1.07x a plain light against 1.7-1.9x; issue 13, tenth
  session; the light's *Halftone Shell* setting off keeps the transparent shell). Cells whose receiver is close
  to the shell open less (:func:`set_near`: EEVEE leaks through a shell near its receiver). Either way the
  Cycles output is a plain Transparent BSDF, so Cycles renders exactly as without it;
* shadow linking: every twin ignores the other lights' shells (EEVEE honours blocker collections; measured);
* shadow detail from the view: EEVEE redraws a transparent caster's shadow pages every sample, so the twin's
  shadow map costs samples x pages. Its resolution limit (:func:`resolution_limit`) lets a shadow texel cover up
  to ``TWIN_TEXEL_PIXELS`` render pixels where the camera sees the light land, from the scene camera and
  resolution (EEVEE's own choice is 0.5-1 pixel), refreshed by operators/eevee_watch.py when they change.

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
from ..ldrm_addon.shell import (LUMA, ShellLevels, cell_reach, film_pixel_radius, halftone_cell_count, halftone_cells,
                                 halftone_exponent, near_exponent, reach_blocks, reference_reach, shell_levels,
                                 shell_mesh, twin_resolution_limit, uses_halftone)
from ..node_groups import halftone, projection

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
KIND_KEY = "ldrm_shell_kind"  # on twin light data and shell meshes: "halftone" or "transparent"
# on a halftone mesh: the version of ldrm_addon.shell.reach_gain its ldrm_near came from; another one is rebuilt
NEAR_KEY, NEAR_VERSION = "ldrm_near_version", 1
NEAR_PLACE = "ldrm_near_place"  # on a halftone mesh: where the light's users were when ldrm_near was found
MODIFIER = "LDRM Halftone"     # the halftone shell's geometry nodes modifier
HALF_KEY = "ldrm_shell_half"   # on twin light data: the shell's half-size it was built with
TWIN_LIMIT = "ldrm_resolution_limit"  # on twin light data: the shadow resolution limit the view asks for (0: none)
VIEW_KEY = "ldrm_view_key"            # on twin light data: the camera, resolution and light positions it came from
VIEW_SPACING_DEG = 10.0  # rays from the light to find where it lands in view (410 a position)
# EEVEE's coarsest shadow level is a 128-texel cube face (texel diagonal 2 sqrt 2 / 128 at 1 m): a larger limit
# changes nothing (measured: 0.02 and 0.04 cost the same).
LIMIT_MAX = 2.0 * 2.0 ** 0.5 / 128


def _own_parts(users) -> set:
    """The objects using the light and everything parented to them (a torch's handle, its flame fan): what rays
    from the light step past."""
    parts = set(users)
    for u in users:
        parts.update(u.children_recursive)
    return parts


def _nearest_surface(scene, users) -> float:
    """Distance from the light to the nearest rendered surface, along 26 rays (faces, edges, corners), from
    every object using the light; what is parented to the light (a torch's handle, the flame fan) is skipped."""
    import mathutils

    skip = _own_parts(users)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    rays = [mathutils.Vector((x, y, z)).normalized() for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)
            if (x, y, z) != (0, 0, 0)]
    best = float("inf")
    for u in users:
        origin = u.matrix_world.translation.copy()
        for d in rays:
            p = _first_surface(scene, depsgraph, origin, d, skip, distance=SHELL_MAX * CORNER * 2)
            if p is not None:
                best = min(best, (p - origin).length)
    return best


def _first_surface(scene, depsgraph, origin, direction, skip, distance=1e4):
    """The first rendered surface along a ray, stepping past ``skip`` and the managed helpers; None if none."""
    o, left = origin, distance
    for _ in range(8):
        hit, loc, _, _, obj, _ = scene.ray_cast(depsgraph, o, direction, distance=left)
        if not hit:
            return None
        obj = getattr(obj, "original", obj)
        if obj not in skip and not obj.hide_render and SHELL_TAG not in obj:
            return loc
        left -= (loc - o).length
        o = loc + direction * 1e-4
    return None


def _camera_pixel(scene):
    """(pixel radius, perspective) of the scene camera at its render resolution, or None (no camera, or one
    EEVEE cannot render: panoramic)."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA" or cam.data.type == "PANO":
        return None
    r = scene.render
    rx, ry = r.resolution_x * r.resolution_percentage / 100.0, r.resolution_y * r.resolution_percentage / 100.0
    frame = cam.data.view_frame(scene=scene)
    xs, ys = [v.x for v in frame], [v.y for v in frame]
    persp = cam.data.type != "ORTHO"
    depth = -frame[0].z if persp else 1.0
    return film_pixel_radius((max(xs) - min(xs)) / depth, (max(ys) - min(ys)) / depth, rx, ry), persp


def resolution_limit(scene, users, frames: int = 3) -> float:
    """The twin's shadow resolution limit (absolute: a texel's diagonal at 1 m) for a texel no wider than
    ``TWIN_TEXEL_PIXELS`` render pixels wherever the camera sees this light land, over ``frames`` frames of the
    range (first, middle, last: the camera and the light may move); 0.0 (EEVEE's own choice) if the camera sees
    none of it. Rays on a Fibonacci sphere from every object using the light find the lit surfaces; a surface
    counts if it is inside the camera's view and nothing stands between it and the camera."""
    import mathutils
    from bpy_extras.object_utils import world_to_camera_view

    from ..ldrm_addon.cluster import fibonacci_directions

    if _camera_pixel(scene) is None or not users:
        return 0.0
    n = int(np.ceil(4.0 * np.pi / np.radians(VIEW_SPACING_DEG) ** 2))
    dirs = [mathutils.Vector(d) for d in fibonacci_directions(n)]
    skip = _own_parts(users)
    sample = sorted({int(round(f)) for f in np.linspace(scene.frame_start, scene.frame_end, max(1, frames))})
    current = scene.frame_current
    depth, dist, limits = [], [], []
    try:
        for f in sample:
            if len(sample) > 1:
                scene.frame_set(f)
            pixel, persp = _camera_pixel(scene)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            cam = scene.camera
            cw = cam.matrix_world.normalized()
            eye, back = cw.translation, cw.to_3x3() @ mathutils.Vector((0.0, 0.0, 1.0))
            to_cam = cw.inverted()
            near, far = cam.data.clip_start, cam.data.clip_end
            for u in users:
                origin = u.matrix_world.translation.copy()
                to_light = u.matrix_world.normalized().inverted()
                for d in dirs:
                    p = _first_surface(scene, depsgraph, origin, d, skip)
                    if p is None:
                        continue
                    v = world_to_camera_view(scene, cam, p)
                    if not (0.0 <= v.x <= 1.0 and 0.0 <= v.y <= 1.0 and near < v.z < far):
                        continue
                    # seen by the camera: nothing between (perspective: towards the eye; orthographic: along
                    # the view axis)
                    ray = (eye - p) if persp else back * v.z
                    seen = _first_surface(scene, depsgraph, p + ray.normalized() * 1e-3, ray.normalized(), set(),
                                          distance=max(ray.length - 2e-3, 0.0))
                    if seen is not None:
                        continue
                    lp = to_light @ p
                    depth.append(-(to_cam @ p).z)
                    dist.append(max(abs(lp.x), abs(lp.y), abs(lp.z)))
            limits.append(twin_resolution_limit(depth, dist, pixel, persp))
            depth, dist = [], []
    finally:
        if len(sample) > 1:
            scene.frame_set(current)
    found = [x for x in limits if x > 0.0]
    return float(min(min(found), LIMIT_MAX)) if found else 0.0


_OBJECT_PATHS = ("location", "rotation_mode", "rotation_euler", "rotation_quaternion", "rotation_axis_angle",
                 "scale", "delta_location", "delta_rotation_euler", "delta_rotation_quaternion", "delta_scale")
_CAMERA_PATHS = ("type", "lens", "ortho_scale", "sensor_width", "sensor_height", "sensor_fit", "shift_x", "shift_y",
                 "clip_start", "clip_end")


def _round(v):
    return round(v, 5) if isinstance(v, float) else v


def _animated(idblock) -> tuple[set, list]:
    """The (path, index) channels of ``idblock`` that F-curves or drivers set, and its F-curves' keys as text."""
    cb = compat.channelbag(idblock, create=False)
    curves = list(cb.fcurves) if cb is not None else []
    ad = idblock.animation_data
    drivers = list(ad.drivers) if ad is not None else []
    keys = sorted((fc.data_path, fc.array_index, [tuple(_round(v) for v in k.co) for k in fc.keyframe_points])
                  for fc in curves)
    keys += sorted((d.data_path, d.array_index, "driver") for d in drivers)
    return {(fc.data_path, fc.array_index) for fc in curves + drivers}, keys


def _state(idblock, paths) -> list:
    """``idblock``'s values at ``paths`` that no F-curve or driver sets, and its animation's keys: what it is over
    the whole range, whatever the current frame (an animated value changes from frame to frame)."""
    moved, keys = _animated(idblock)
    out = [keys]
    for path in paths:
        v = getattr(idblock, path)
        if isinstance(v, (str, int, float, bool)):
            out.append(_round(v) if (path, 0) not in moved and (path, -1) not in moved else None)
        else:
            out.append([_round(x) if (path, i) not in moved else None for i, x in enumerate(v)])
    return out


def _place(ob, seen: frozenset = frozenset()) -> list:
    """Where ``ob`` is over the frame range, as a value that does not change with the current frame: its world
    matrix when neither it nor a parent is animated or constrained (the usual case), else, up its parents, each
    one's animation keys, unanimated transform values, parent inverse and constraints, with each constraint
    target's own place (``seen`` stops a loop of targets)."""
    chain = []
    o = ob
    while o is not None:
        chain.append(o)
        o = o.parent
    if not any(_animated(o)[1] or len(o.constraints) for o in chain):
        return [round(v, 4) for row in ob.matrix_world for v in row]
    seen = seen | {o.name for o in chain}

    def target(c):
        t = getattr(c, "target", None)
        if not isinstance(t, bpy.types.Object):
            return None
        return [t.name, getattr(c, "subtarget", ""), None if t.name in seen else _place(t, seen)]

    return [[o.name, _state(o, _OBJECT_PATHS), [round(v, 4) for row in o.matrix_parent_inverse for v in row],
             [(c.type, c.name, target(c), round(c.influence, 4)) for c in o.constraints]] for o in chain]


def view_key(scene, users) -> str:
    """What :func:`resolution_limit` depends on, as text: the camera, the render resolution and range, and
    where the light's users are (and the scene's shadow step count, which the halftone's exponent follows);
    frame-independent, so that a moving camera or light does not look changed on every frame (animated objects
    by their animation, :func:`_place`)."""
    r, cam = scene.render, scene.camera
    parts = [r.resolution_x, r.resolution_y, r.resolution_percentage, r.pixel_aspect_x, r.pixel_aspect_y,
             scene.frame_start, scene.frame_end, scene.eevee.shadow_step_count]
    if cam is not None and cam.type == "CAMERA":
        parts += [cam.name, _state(cam.data, _CAMERA_PATHS), _place(cam)]
    parts += [_place(u) for u in users]
    return repr(parts)


def kind_changed(light, scene) -> bool:
    """True when ``light``'s shell is of the other kind than its radius, its *Halftone Shell* setting and the
    scene's shadow step count now ask for (``uses_halftone``; Paper Settings changes the step count), or is a
    halftone from before the near-wall correction (no ``ldrm_near``) or from another version of it
    (``NEAR_VERSION``): the shell must be rebuilt."""
    from .eevee import _users

    helpers = managed(light.ldrm.eevee_collection)
    twins = [o.data for o in helpers if o.type == "LIGHT"]
    if not twins:
        return False
    if any(o.type == "MESH" and o.data.get(KIND_KEY) == "halftone" and (
            halftone.NEAR_ATTR not in o.data.attributes or o.data.get(NEAR_KEY) != NEAR_VERSION) for o in helpers):
        return True
    # a shell built before the halftone existed has no half-size on its twin: it gets the kind it asks for now
    half = float(twins[0][HALF_KEY]) if HALF_KEY in twins[0] else half_size(light, scene, _users(light))
    return twins[0].get(KIND_KEY) != ("halftone" if wants_halftone(light, scene, half) else "transparent")


def wants_halftone(light, scene, half: float) -> bool:
    """The halftone shell for ``light`` with a shell of ``half``-size in ``scene``: its *Halftone Shell* setting
    and ``ldrm_addon.shell.uses_halftone`` of its radius and the scene's shadow step count."""
    return bool(light.ldrm.eevee_halftone
                and uses_halftone(light.shadow_soft_size, half, scene.eevee.shadow_step_count))


def view_changed(light, scene) -> bool:
    """True when the camera, resolution or the light's place changed since its twin's shadow detail was set."""
    from .eevee import _users

    coll = light.ldrm.eevee_collection
    twins = [o.data for o in managed(coll) if o.type == "LIGHT"]
    if not twins or VIEW_KEY not in twins[0]:
        return False
    return twins[0][VIEW_KEY] != view_key(scene, _users(light))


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


def _shell_mesh_data(light, layout: CubeLayout, half: float, halftone_shell: bool = False) -> bpy.types.Mesh:
    name = f"LDRM Shell {light.name}"
    me = bpy.data.meshes.new(name)
    if halftone_shell:  # separate cell quads with their atlas UV and pivot (node_groups/halftone.py sizes them)
        v, q, uv, pivot = halftone_cells(layout, halftone_cell_count(layout))
        me.vertices.add(len(v))
        me.vertices.foreach_set("co", (v * half).astype(np.float32).ravel())
        me.loops.add(q.size)
        me.loops.foreach_set("vertex_index", q.astype(np.int32).ravel())
        me.polygons.add(len(q))
        me.polygons.foreach_set("loop_start", (4 * np.arange(len(q))).astype(np.int32))
        me.update()
        for attr, values in ((halftone.UV_ATTR, np.c_[uv, np.zeros(len(uv))]), (halftone.PIVOT_ATTR, pivot * half)):
            a = me.attributes.new(attr, "FLOAT_VECTOR", "FACE")
            a.data.foreach_set("vector", values.astype(np.float32).ravel())
        me[KIND_KEY] = "halftone"
    else:
        v, f, uv = shell_mesh(layout)
        me.from_pydata([tuple(p) for p in v * half], [], [tuple(int(i) for i in q) for q in f])
        layer = me.uv_layers.new(name="UVMap")
        for poly in me.polygons:
            for li in poly.loop_indices:
                layer.data[li].uv = tuple(uv[me.loops[li].vertex_index])
        me[KIND_KEY] = "transparent"
    me[SHELL_TAG] = "shell"
    return me


def set_near(mesh, scene, users, half: float, radius: float) -> None:
    """Write the halftone ``mesh``'s face attribute ``ldrm_near`` (``ldrm_addon.shell.near_exponent``): how much
    less each cell opens because its receiver is close to the shell. One ray a block of cells
    (``ldrm_addon.shell.reach_blocks``) from every object using the light, past the light's own children and the
    helpers; with several users a cell takes the largest reach (the least correction) of them. Rays stop at
    the light's ``reference_reach`` (its ``radius``), beyond which nothing is corrected."""
    import mathutils

    centres = np.zeros(3 * len(mesh.polygons), dtype=np.float32)
    mesh.polygons.foreach_get("center", centres)
    dirs, index = reach_blocks(centres.reshape(-1, 3).astype(np.float64) / half)
    skip = _own_parts(users)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    rho = np.zeros(len(dirs))
    for u in users:
        m = u.matrix_world
        origin, to_local, m3 = m.translation.copy(), m.inverted_safe(), m.to_3x3()
        far = reference_reach(radius) * CORNER * half * max(abs(v) for v in m.to_scale())
        hits = np.full((len(dirs), 3), np.inf)
        for i, d in enumerate(dirs):
            p = _first_surface(scene, depsgraph, origin, (m3 @ mathutils.Vector(d)).normalized(), skip, far)
            if p is not None:
                hits[i] = tuple(to_local @ p)
        rho = np.maximum(rho, cell_reach(hits, half))
    near = near_exponent(rho, radius)[index] if len(users) else np.zeros(len(index), dtype=np.float32)
    attr = mesh.attributes.get(halftone.NEAR_ATTR) or mesh.attributes.new(halftone.NEAR_ATTR, "FLOAT", "FACE")
    attr.data.foreach_set("value", near.astype(np.float32))
    mesh[NEAR_KEY] = NEAR_VERSION
    mesh[NEAR_PLACE] = repr([_place(u) for u in users])
    mesh.update()


def _exponent(light, scene) -> float:
    return halftone_exponent(light.shadow_soft_size, scene.eevee.shadow_step_count)


def _halftone_group(light, scene, peak: float) -> bpy.types.NodeTree:
    """The light's halftone geometry nodes group, playing the same file on every frame as its light tree."""
    src = light.ldrm.projection.nodes[projection.N_MAP]
    name = f"{halftone.GROUP} ({light.name})"
    existing = bpy.data.node_groups.get(name)
    if existing is not None and existing.get(halftone.OWNER_KEY) != light.name:
        existing = None
    tree = halftone.ensure_group(existing, light.name)
    tree[halftone.OWNER_KEY] = light.name
    halftone.configure_halftone(tree, src.image, projection.read_projection(light.ldrm.projection),
                                src.interpolation, peak, _exponent(light, scene))
    return tree


def _material(light, peak: float, halftone_shell: bool = False) -> bpy.types.Material:
    """Get or (re)build the shell's material: EEVEE output = mix(opaque, transparent, Y(map) / peak), or for the
    halftone shell opaque (its geometry carries the map); Cycles output = Transparent BSDF (Cycles sees through
    it). The Image Texture copies the light tree's image and frame mapping, so both engines play the same file
    on every frame."""
    name = f"LDRM Shell {light.name}"
    mat = bpy.data.materials.get(name)
    if mat is None or mat.get(SHELL_TAG) != light.name:
        mat = bpy.data.materials.new(name)
        mat[SHELL_TAG] = light.name
    tree = compat.material_tree(mat)
    tree.nodes.clear()
    opaque = tree.nodes.new("ShaderNodeBsdfDiffuse")
    opaque.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    surface = opaque.outputs[0]
    if not halftone_shell:  # EEVEE: mix(opaque, transparent, Y(map) / peak)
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
        clear = tree.nodes.new("ShaderNodeBsdfTransparent")
        mix = tree.nodes.new("ShaderNodeMixShader")
        mix.location = (0, 0)
        tree.links.new(tau.outputs[0], mix.inputs[0])
        tree.links.new(opaque.outputs[0], mix.inputs[1])
        tree.links.new(clear.outputs[0], mix.inputs[2])
        surface = mix.outputs[0]
    out_e = tree.nodes.new("ShaderNodeOutputMaterial")
    out_e.target, out_e.location = "EEVEE", (250, 100)
    tree.links.new(surface, out_e.inputs["Surface"])
    cycles_clear = tree.nodes.new("ShaderNodeBsdfTransparent")
    out_c = tree.nodes.new("ShaderNodeOutputMaterial")
    out_c.target, out_c.location = "CYCLES", (250, -150)
    tree.links.new(cycles_clear.outputs[0], out_c.inputs["Surface"])
    # the halftone is an opaque caster (its shadow pages are drawn once a frame); the other shell's shadow is
    # its transparency
    mat.use_transparent_shadow = not halftone_shell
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
    half = half_size(light, scene, users)
    soft = wants_halftone(light, scene, half)
    twin[KIND_KEY] = "halftone" if soft else "transparent"
    twin[HALF_KEY] = half
    twin.energy, twin.color = float(e[0]), tuple(c[0])
    twin[TWIN_LIMIT] = resolution_limit(scene, users)
    twin[VIEW_KEY] = view_key(scene, users)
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
    mesh = _shell_mesh_data(light, layout, half, soft)
    if soft:
        set_near(mesh, scene, users, half, light.shadow_soft_size)
    mesh.materials.append(_material(light, lv.peak, soft))
    group = _halftone_group(light, scene, lv.peak) if soft else None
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
        if group is not None:
            s.modifiers.new(MODIFIER, "NODES").node_group = group
    return [twin]


def sync_twin(twin, light) -> None:
    """The twin's own shadow settings on top of the point light's (see the module docstring)."""
    twin.use_shadow = True
    # the halftone shell is opaque: filtered soft shadows draw its pages once a frame (jitter redraws them every
    # sample); the transparent shell needs jitter (filtered soft shadows darken partial transparency)
    twin.use_shadow_jitter = twin.get(KIND_KEY) != "halftone"
    twin.shadow_jitter_overblur = 0.0
    limit = float(twin.get(TWIN_LIMIT, 0.0))  # from the view (resolution_limit); the light's own if coarser
    own = light.shadow_maximum_resolution if light.use_absolute_resolution else 0.0
    if limit > own:
        twin.use_absolute_resolution = True
        twin.shadow_maximum_resolution = limit
    else:  # the light's own (again, when a refresh finds a finer view than before)
        twin.use_absolute_resolution = light.use_absolute_resolution
        twin.shadow_maximum_resolution = light.shadow_maximum_resolution


def refresh_view(light, scene) -> bool:
    """Give ``light``'s twins the shadow detail of the current view (:func:`resolution_limit`) and its halftone
    the reach of what it shadows (:func:`set_near`) if the camera, resolution, range or the light's place changed
    since they were set; True if they did. Only data change (no objects), so this is cheap enough to run before
    every render (operators/eevee_watch.py)."""
    from .eevee import _users

    twins = {o.data for o in managed(light.ldrm.eevee_collection) if o.type == "LIGHT"}
    users = _users(light)
    if not twins or not users:
        return False
    key = view_key(scene, users)
    if all(t.get(VIEW_KEY) == key for t in twins):
        return False
    limit = resolution_limit(scene, users)
    for t in twins:
        t[TWIN_LIMIT], t[VIEW_KEY] = limit, key
        sync_twin(t, light)
    half = next((float(t[HALF_KEY]) for t in twins if HALF_KEY in t), None)
    for me in {o.data for o in managed(light.ldrm.eevee_collection) if o.type == "MESH"}:
        moved = me.get(NEAR_PLACE) != repr([_place(u) for u in users])  # not for a camera or resolution change
        if me.get(KIND_KEY) == "halftone" and half and moved:  # what its cells shadow moved with the light
            set_near(me, scene, users, half, light.shadow_soft_size)
    for o in managed(light.ldrm.eevee_collection):  # the halftone's response follows the shadow step count
        for m in o.modifiers:
            if m.type == "NODES" and m.node_group is not None and halftone.N_OPEN in m.node_group.nodes:
                halftone.set_exponent(m.node_group, _exponent(light, scene))
    return True


def managed(coll) -> list:
    """The twin and shell objects in ``coll``."""
    return [o for o in coll.objects if SHELL_TAG in o] if coll is not None else []


def remove(coll) -> None:
    """Delete the twins and shells in ``coll`` with their data, actions, materials and blocker collections."""
    datas, actions, mats, groups = set(), set(), set(), set()
    for o in managed(coll):
        datas.add(o.data)
        groups.update(m.node_group for m in o.modifiers if m.type == "NODES" and m.node_group is not None
                      and m.node_group.get(halftone.OWNER_KEY))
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
    for g in groups:
        if g.users == 0:
            bpy.data.node_groups.remove(g)


def _is_bystander(ob) -> bool:
    """A light that is not a twin and not an active LDRM light (those are silenced in EEVEE): the artist's
    other lights, and the spots of LDRM lights set up with the cluster."""
    if ob.type != "LIGHT" or ob.get(SHELL_TAG) == "twin":
        return False
    settings = getattr(ob.data, "ldrm", None)
    return not (settings is not None and settings.enabled and settings.eevee_active)


def _set_links(ob, blockers: list) -> bool:
    """Give ``ob`` an LDRM blocker collection holding exactly ``blockers``, all excluded (none if empty), without
    writing what is already so (a write would wake the depsgraph handler again). True if it changed."""
    coll = ob.light_linking.blocker_collection
    ours = coll is not None and coll.get(LINK_TAG)
    if not blockers:
        if not ours:
            return False
        ob.light_linking.blocker_collection = None
        if coll.users == 0:
            bpy.data.collections.remove(coll)
        return True
    changed = False
    if not ours:
        coll = bpy.data.collections.new(f"LDRM Shadow Links {ob.name}")
        coll[LINK_TAG] = True
        ob.light_linking.blocker_collection = coll
        changed = True
    for o in list(coll.objects):
        if o not in blockers:
            coll.objects.unlink(o)
            changed = True
    for b in blockers:
        if b.name not in coll.objects:
            coll.objects.link(b)
            changed = True
    for item in coll.collection_objects:
        if item.light_linking.link_state != "EXCLUDE":
            item.light_linking.link_state = "EXCLUDE"
            changed = True
    return changed


def relink_shadows(eevee: bool = True) -> tuple[bool, list[str]]:
    """Shadow linking, so that a shell shadows only its own twin: every twin ignores the other lights' shells (a
    torch's cube must not print its pattern into a neighbour's light), and, when ``eevee`` (the scene renders in
    EEVEE), every other light ignores all shells (a fill light or the sun must not cast a shell's shadow). For
    another engine the other lights' links are removed again: the shells do not render there
    (eevee_watch.show_for_engine), and Cycles pays for any light with a blocker collection. A light whose
    blocker collection is the artist's own is left alone. Returns (whether anything changed, the names of those
    lights: the shells shadow them in EEVEE). Rebuilt whenever a shell is made or removed, and by eevee_watch
    before renders; writes nothing that is already so."""
    shells = [o for o in bpy.data.objects if o.get(SHELL_TAG) == "shell"]
    own, changed = [], False
    for ob in bpy.data.objects:
        if ob.type != "LIGHT":
            continue
        if ob.get(SHELL_TAG) == "twin":
            changed |= _set_links(ob, [s for s in shells if s.parent is not ob.parent])
        elif _is_bystander(ob) or ob.light_linking.blocker_collection is not None:
            coll = ob.light_linking.blocker_collection
            if coll is not None and not coll.get(LINK_TAG):
                if shells and eevee and _is_bystander(ob):
                    own.append(ob.name)
                continue
            changed |= _set_links(ob, shells if eevee and _is_bystander(ob) else [])
    return changed, own
