"""The Shadow Shell EEVEE method: one EEVEE-only point light inside a cube whose shadow is the map.

``ldrm_addon/shell.py`` explains the idea (the paper's box around the light, built literally). Per LDRM light:

* a *twin* point light (EEVEE only: its light node tree's strength is 0, so Cycles adds nothing for it) with the
  point light's shadow settings, keyed per frame to ``power x peak`` in the map's mean colour. Under the
  transparent shell it uses jittered soft shadows with no over-blur, because EEVEE's filtered soft shadow darkens
  partial transparency (50 % transmission shows as 32 % filtered, 49 % jittered). Under the halftone it uses
  filtered soft shadows (jitter would redraw every shadow page every sample), the cells opened for EEVEE's
  response (``ldrm_addon.shell.halftone_exponent``);
* a *shell* cube around it, seen only by shadows. For a hard light (``uses_halftone`` false: radius under a
  tenth of the shell's half-size) six UV-mapped quads whose EEVEE material passes ``Y(map) / peak`` through the
  same image (and image user: frame mapping) the light tree plays. For a soft light an opaque *halftone*: every
  face split into cells, each an opaque square sized per frame from the same image by a geometry nodes modifier
  (node_groups/halftone.py), so EEVEE draws its shadow pages once a frame instead of every sample (the light's
  *Halftone Shell* setting off keeps the transparent shell). Cells whose receiver is close to the shell open less
  (:func:`set_near`: EEVEE's soft shadow leaks through a shell near its receiver). Either way the Cycles output is
  a plain Transparent BSDF, so Cycles renders exactly as without it.

Shadow linking (operators/eevee_links.py) makes each shell shadow only its own twin; the twin's shadow detail
follows the view (operators/eevee_view.py). Both objects are parented to every object using the light, so they
turn and dance with it, in the light's helper collection (operators/eevee_helpers.py).
"""

from __future__ import annotations

import os

import bpy
import numpy as np

from .. import compat
from ..ldrm_addon.blackbody import LUMINANCE_REC709
from ..ldrm_addon.cluster import energy_and_colour
from ..ldrm_addon.cubemap import CubeLayout
from ..ldrm_addon.errors import BakeIOError
from ..ldrm_addon.imageio import read_image
from ..ldrm_addon.shell import (ShellLevels, cell_reach, halftone_exponent, halftone_levels,
                                near_exponent, reach_blocks, reference_reach, shell_levels, shell_mesh,
                                uses_halftone)
from ..node_groups import halftone, projection
from .common import follow_user_collections, light_users, remove_unused
from .eevee_helpers import (HALF_KEY, KIND_KEY, LIMIT_KEY, NEAR_KEY, NEAR_PLACE, SHELL_TAG, VIEW_KEY,
                            EeveeHelpers, key_power, render_only_in_eevee, silence_node_tree, sync_twin)
from .eevee_rays import first_surface, nearest_surface, own_parts
from .eevee_view import place, resolution_limit, view_key

# Shell half-size: about 5 light radii (a jittered shadow origin must stay well inside the cube: the pattern
# blurs by about radius / half-size, 11 degrees at 5x), but short of the nearest surface around the light (what is
# inside the cube is lit unpatterned), never under 1.2 radii, twice the shadow clip start or 5 cm.
SHELL_PER_RADIUS = 5.0
SHELL_MIN_RADII = 1.2
SHELL_MIN = 0.05
SHELL_MAX = 1.0
CORNER = 3.0 ** 0.5  # a cube corner is this far out per unit half-size
NEAR_VERSION = 2  # of ldrm_addon.shell.reach_gain: a halftone whose ldrm_near came from another one is rebuilt
MODIFIER = "LDRM Halftone"  # the halftone shell's geometry nodes modifier


def kind_changed(light, scene) -> bool:
    """True when ``light``'s shell is of the other kind than its radius, its *Halftone Shell* setting and the
    scene's shadow step count now ask for (``uses_halftone``; Paper Settings changes the step count), or is a
    halftone from before the near-wall correction (no ``ldrm_near``) or from another version of it
    (``NEAR_VERSION``), or without its viewport cells (no ``ldrm_level``): the shell must be rebuilt."""
    helpers = EeveeHelpers(light).shell_objects()
    twins = [o.data for o in helpers if o.type == "LIGHT"]
    if not twins:
        return False
    if any(o.type == "MESH" and o.data.get(KIND_KEY) == "halftone" and (
            halftone.NEAR_ATTR not in o.data.attributes or o.data.get(NEAR_KEY) != NEAR_VERSION
            or halftone.LEVEL_ATTR not in o.data.attributes) for o in helpers):
        return True
    # a shell built before the halftone existed has no half-size on its twin: it gets the kind it asks for now
    half = float(twins[0][HALF_KEY]) if HALF_KEY in twins[0] else half_size(light, scene, light_users(light))
    return twins[0].get(KIND_KEY) != ("halftone" if wants_halftone(light, scene, half) else "transparent")


def wants_halftone(light, scene, half: float) -> bool:
    """The halftone shell for ``light`` with a shell of ``half``-size in ``scene``: its *Halftone Shell* setting
    and ``ldrm_addon.shell.uses_halftone`` of its radius and the scene's shadow step count."""
    return bool(light.ldrm.eevee_halftone
                and uses_halftone(light.shadow_soft_size, half, scene.eevee.shadow_step_count))


def view_changed(light, scene) -> bool:
    """True when the camera, resolution or the light's place changed since its twin's shadow detail was set."""
    twins = EeveeHelpers(light).twins()
    if not twins or VIEW_KEY not in twins[0]:
        return False
    return twins[0][VIEW_KEY] != view_key(scene, light_users(light))


def half_size(light, scene=None, users=()) -> float:
    """The shell's half-size in metres (light-local), from the light's radius, its shadow clip start and the
    nearest surface around it."""
    r = light.shadow_soft_size
    want = SHELL_PER_RADIUS * r
    if scene is not None and users:
        want = min(want, 0.9 * nearest_surface(scene, users, SHELL_MAX * CORNER * 2) / CORNER)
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
        v, q, uv, pivot, level = halftone_levels(layout, spread=light.shadow_soft_size / half)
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
        me.attributes.new(halftone.LEVEL_ATTR, "INT", "FACE").data.foreach_set("value", level.astype(np.int32))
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


def set_near(mesh, scene, users, half: float) -> None:
    """Write the halftone ``mesh``'s face attribute ``ldrm_near`` (``ldrm_addon.shell.near_exponent``): how much
    less each cell opens because its receiver is close to the shell. One ray a block of cells
    (``ldrm_addon.shell.reach_blocks``) from every object using the light, past the light's own children and the
    helpers; with several users a cell takes the largest reach (the least correction) of them. Rays stop at
    the shell's ``reference_reach``, beyond which nothing is corrected."""
    import mathutils

    centres = np.zeros(3 * len(mesh.polygons), dtype=np.float32)
    mesh.polygons.foreach_get("center", centres)
    dirs, index = reach_blocks(centres.reshape(-1, 3).astype(np.float64) / half)
    skip = own_parts(users)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    rho = np.zeros(len(dirs))
    for u in users:
        m = u.matrix_world
        origin, to_local, m3 = m.translation.copy(), m.inverted_safe(), m.to_3x3()
        far = reference_reach(half) * CORNER * half * max(abs(v) for v in m.to_scale())
        hits = np.full((len(dirs), 3), np.inf)
        for i, d in enumerate(dirs):
            p = first_surface(scene, depsgraph, origin, (m3 @ mathutils.Vector(d)).normalized(), skip, far)
            if p is not None:
                hits[i] = tuple(to_local @ p)
        rho = np.maximum(rho, cell_reach(hits, half))
    near = near_exponent(rho, half)[index] if len(users) else np.zeros(len(index), dtype=np.float32)
    attr = mesh.attributes.get(halftone.NEAR_ATTR) or mesh.attributes.new(halftone.NEAR_ATTR, "FLOAT", "FACE")
    attr.data.foreach_set("value", near.astype(np.float32))
    mesh[NEAR_KEY] = NEAR_VERSION
    mesh[NEAR_PLACE] = repr([place(u) for u in users])
    mesh.update()


def _exponent(light, scene, half: float) -> float:
    return halftone_exponent(half, scene.eevee.shadow_step_count)


def _halftone_group(light, scene, peak: float, half: float) -> bpy.types.NodeTree:
    """The light's halftone geometry nodes group, playing the same file on every frame as its light tree."""
    src = light.ldrm.projection.nodes[projection.N_MAP]
    name = f"{halftone.GROUP} ({light.name})"
    existing = bpy.data.node_groups.get(name)
    if existing is not None and existing.get(halftone.OWNER_KEY) != light.name:
        existing = None
    tree = halftone.ensure_group(existing, light.name)
    tree[halftone.OWNER_KEY] = light.name
    halftone.configure_halftone(tree, src.image, projection.read_projection(light.ldrm.projection),
                                src.interpolation, peak, _exponent(light, scene, half))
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
        luma = tree.nodes.new("ShaderNodeVectorMath")  # Y = the engine's Rec.709 weights (ldrm_addon.blackbody.LUMINANCE_REC709)
        luma.operation = "DOT_PRODUCT"
        luma.inputs[1].default_value = tuple(float(c) for c in LUMINANCE_REC709)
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
          lv: ShellLevels) -> dict:
    """Make the twin light and the shell for every object in ``users``; ``rgb`` (frames, 3) is the twin's
    power per frame in light units (energy x colour). Returns a summary for the report."""
    e, c = energy_and_colour(rgb)
    twin = bpy.data.lights.new(f"LDRM EEVEE {light.name}", "POINT")
    twin[SHELL_TAG] = "twin"
    half = half_size(light, scene, users)
    soft = wants_halftone(light, scene, half)
    twin[KIND_KEY] = "halftone" if soft else "transparent"
    twin[HALF_KEY] = half
    twin[LIMIT_KEY] = resolution_limit(scene, users)
    twin[VIEW_KEY] = view_key(scene, users)
    key_power(twin, frames, e, c, bpy.data.actions.new(f"LDRM EEVEE {light.name}") if len(frames) > 1 else None)
    EeveeHelpers(light).copy_settings([twin])
    silence_node_tree(twin)
    mesh = _shell_mesh_data(light, layout, half, soft)
    if soft:
        set_near(mesh, scene, users, half)
    mesh.materials.append(_material(light, lv.peak, soft))
    group = _halftone_group(light, scene, lv.peak, half) if soft else None
    for parent in users:
        t = bpy.data.objects.new(f"LDRM EEVEE {parent.name}", twin)
        s = bpy.data.objects.new(f"LDRM Shell {parent.name}", mesh)
        for o, kind in ((t, "twin"), (s, "shell")):
            o[SHELL_TAG] = kind
            coll.objects.link(o)
            o.parent = parent
            follow_user_collections(o, parent, coll)  # a collection instance of the torch brings it
            o.hide_select = True
        # the shell is there for shadows only: no camera, reflection or refraction ray sees it
        s.visible_camera = s.visible_diffuse = s.visible_glossy = False
        s.visible_transmission = s.visible_volume_scatter = False
        s.display_type = "WIRE"
        for o in (t, s):
            render_only_in_eevee(o)
        if group is not None:
            s.modifiers.new(MODIFIER, "NODES").node_group = group
    return {"method": "shell", "spots": 0, "objects": len(users), "frames": len(frames), "shadowed": 1,
            "halftone": soft}


def refresh_view(light, scene) -> bool:
    """Give ``light``'s twins the shadow detail of the current view (:func:`resolution_limit`) and its halftone
    the reach of what it shadows (:func:`set_near`) if the camera, resolution, range or the light's place changed
    since they were set; True if they did. Only data change (no objects), so this is cheap enough to run before
    every render (operators/eevee_watch.py)."""
    helpers = EeveeHelpers(light)
    twins = helpers.twins()
    users = light_users(light)
    if not twins or not users:
        return False
    key = view_key(scene, users)
    if all(t.get(VIEW_KEY) == key for t in twins):
        return False
    apply_view(light, scene, users, twins, helpers.shell_objects(), key)
    return True


def apply_view(light, scene, users, twins: list, parts: list, key: str) -> None:
    """Fit ``light``'s helpers to the view whose :func:`view_key` is ``key``: the twin light data ``twins`` get its
    shadow detail (:func:`resolution_limit`), the halftone meshes of ``parts`` (the twin and shell objects) the
    reach of what they shadow (:func:`set_near`) if ``users`` moved since (not for a camera or resolution change),
    and their geometry nodes the exponent of the scene's shadow step count (a library's group gets a copy)."""
    limit = resolution_limit(scene, users)
    for t in twins:
        t[LIMIT_KEY], t[VIEW_KEY] = limit, key
        sync_twin(t, light)
    half = next((float(t[HALF_KEY]) for t in twins if HALF_KEY in t), None)
    where = repr([place(u) for u in users])
    for me in dict.fromkeys(o.data for o in parts if o.type == "MESH"):
        if me.get(KIND_KEY) == "halftone" and half and me.get(NEAR_PLACE) != where:
            set_near(me, scene, users, half)
    if not half:
        return
    exponent = _exponent(light, scene, half)
    for m in [m for o in parts for m in o.modifiers if m.type == "NODES" and m.node_group is not None]:
        group = m.node_group
        if halftone.N_OPEN not in group.nodes or abs(float(group.get(halftone.EXPONENT_KEY, 0.0)) - exponent) < 1e-9:
            continue
        if group.library is not None:  # a library override's: the shot's step count in a group of its own
            m.node_group = group = group.copy()
        halftone.set_exponent(group, exponent)

OWN_COPY_OF = "ldrm_own_copy_of"  # on an override's own copy of a library helper's data: what it was copied from


def _library_stamp(block) -> str:
    """What a library helper's data holds that its override's own copy must follow: the helpers' custom
    properties (its kind, half-size, settings and view keys; not the add-on's registered settings, which Blender
    4.5 lists among them once set) and, for a mesh, its cell count."""
    def plain(v):  # an ID property array or group as its values (their repr is their address)
        return v.to_list() if hasattr(v, "to_list") else v.to_dict() if hasattr(v, "to_dict") else v

    parts = [(k, plain(block[k])) for k in sorted(block.keys()) if k.startswith("ldrm_") and k != OWN_COPY_OF]
    if isinstance(block, bpy.types.Mesh):
        parts.append(("cells", len(block.polygons)))
    return f"{block.name_full}|{parts!r}"


def _own_copy(ob) -> bool:
    """Give the overridden helper ``ob`` its own local copy of its library data (the override records the
    new pointer; nothing linked changes), made anew when the library's changed since; True if a copy was made."""
    ref = ob.override_library.reference if ob.override_library is not None else None
    src = ref.data if ref is not None else None
    if src is None:
        return False
    stamp = _library_stamp(src)
    if ob.data is not None and ob.data.library is None and ob.data.get(OWN_COPY_OF) == stamp:
        return False
    old = ob.data
    ob.data = src.copy()
    ob.data[OWN_COPY_OF] = stamp
    if old is not None and old.library is None:
        remove_unused([old])
    return True


def refresh_override_view(torch, scene) -> bool:
    """A library override ``torch`` of an LDRM light: :func:`refresh_view` for its overridden helpers, whose data
    is the library's, fitted where the torch stood there. When the shot's view of it differs, its helpers get
    their own local copies of that data (:func:`_own_copy`; the override records them and they are saved with
    the shot), which take the shot's shadow detail, near-wall reach and shadow step count. True if anything
    changed. Nothing linked is changed: a shell of another kind or size needs the library's set-up."""
    light = torch.data
    parts = [o for o in torch.children if SHELL_TAG in o and o.override_library is not None]
    twins = [o for o in parts if o.type == "LIGHT"]
    if not twins:
        return False
    # an own copy of data the library has changed since (a re-fit there) is made anew, with the library's view
    renewed = [_own_copy(o) for o in parts if o.data is not None and o.data.library is None]
    key = view_key(scene, [torch])
    if all(t.data.get(VIEW_KEY) == key for t in twins):
        return any(renewed)
    for o in parts:
        _own_copy(o)
    apply_view(light, scene, [torch], list(dict.fromkeys(t.data for t in twins)), parts, key)
    return True

