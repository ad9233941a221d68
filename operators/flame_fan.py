"""A light's flame fan: planes parented to every object that uses the light, showing the flame material.

* :func:`build_fan` gives every object that uses the light N planes, each turned 180/N degrees about the world
  vertical from the last, all showing one mesh (one rectangle) with one material per light that plays the
  sequence. Get-or-create: re-running replaces the fan, never duplicates it.
* *Face Camera* (default): the fan is one plane that a Locked Track constraint turns about the vertical to the
  scene camera, so no azimuth shows a seam or mirrored copies. The fan holds the light's rest position while the
  light's dancing shadows move it (:func:`hold_at_rest`): the flame stays on its fuel.
* The fan is scenery, not a light: it casts no shadow by default (``visible_shadow``, for Cycles and EEVEE),
  diffuse and volume rays do not see it and Cycles does not sample it as an emitter (the point light already
  carries the flame's light; the fan lighting the scene too would count it twice). Camera, glossy and
  transmission rays see it, so it shows in mirrors and through glass.
"""

from __future__ import annotations

import math

import bpy
import numpy as np

from .. import compat
from ..ldrm_addon.errors import ParameterError
from .common import follow_user_collections, in_master, link_helper_collection
from .flame_material import NODES, SHOWN_KEY, ensure_mesh, set_look

COLLECTION = "LDRM Flames"
PLANE_TAG = "ldrm_flame_plane"       # custom property on managed plane objects: the plane's index in its fan
COLLECTION_TAG = "ldrm_flames"
FACE_CAMERA = "LDRM Face Camera"          # the constraint that turns a camera-facing sprite


def flames_collection() -> bpy.types.Collection | None:
    """The "LDRM Flames" collection, if there is one."""
    return next((c for c in bpy.data.collections if c.get(COLLECTION_TAG)), None)


def _collection(scene) -> bpy.types.Collection:
    coll = flames_collection()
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
        # in the torch's collections (a collection instance of it brings the flame); in "LDRM Flames" when the
        # torch stands in the scene's own collection
        follow_user_collections(plane, obj, coll, keep_own=in_master(obj))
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

