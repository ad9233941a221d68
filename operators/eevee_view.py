"""Where the camera sees an LDRM light land, for its EEVEE twin's shadow detail.

EEVEE redraws a transparent caster's shadow pages every sample, so the twin's shadow map costs samples x pages.
Its resolution limit (:func:`resolution_limit`) lets a shadow texel cover up to
``ldrm_addon.shell.TWIN_TEXEL_PIXELS`` render pixels where the camera sees the light land, from the scene camera
and resolution (EEVEE's own choice is 0.5-1 pixel). :func:`view_key` says what that depends on, frame-independent,
so the upkeep (operators/eevee_watch.py) refreshes it only when the view or the light's place changed.
"""

from __future__ import annotations

import contextlib
import hashlib

import bpy
import numpy as np

from .. import compat
from ..ldrm_addon.shell import film_pixel_radius, twin_resolution_limit
from .eevee_rays import first_surface, own_parts

VIEW_SPACING_DEG = 10.0  # rays from the light to find where it lands in view (410 a position)
# EEVEE's coarsest shadow level is a 128-texel cube face (texel diagonal 2 sqrt 2 / 128 at 1 m): a larger limit
# changes nothing (measured: 0.02 and 0.04 cost the same).
LIMIT_MAX = 2.0 * 2.0 ** 0.5 / 128


def camera_pixel(scene):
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

    if camera_pixel(scene) is None or not users:
        return 0.0
    n = int(np.ceil(4.0 * np.pi / np.radians(VIEW_SPACING_DEG) ** 2))
    dirs = [mathutils.Vector(d) for d in fibonacci_directions(n)]
    skip = own_parts(users)
    sample = sorted({int(round(f)) for f in np.linspace(scene.frame_start, scene.frame_end, max(1, frames))})
    if still(scene):  # every frame sees the same: the current one stands for them (no frame change, which
        sample = [scene.frame_current]  # would evaluate the whole scene, every halftone included)
    current = scene.frame_current
    depth, dist, limits = [], [], []
    try:
        for f in sample:
            if len(sample) > 1:
                scene.frame_set(f)
            pixel, persp = camera_pixel(scene)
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
                    p = first_surface(scene, depsgraph, origin, d, skip)
                    if p is None:
                        continue
                    v = world_to_camera_view(scene, cam, p)
                    if not (0.0 <= v.x <= 1.0 and 0.0 <= v.y <= 1.0 and near < v.z < far):
                        continue
                    # seen by the camera: nothing between (perspective: towards the eye; orthographic: along
                    # the view axis)
                    ray = (eye - p) if persp else back * v.z
                    seen = first_surface(scene, depsgraph, p + ray.normalized() * 1e-3, ray.normalized(), set(),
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


# An object keyed only in place, by at most this much (m; a torch's dancing shadows: under 1 cm over 24 frames),
# counts as still for the shadow detail: that follows a ratio of distances, so 2 cm changes it by under 7 % at
# the 30 cm a soft light's shell keeps from a wall, while EEVEE's shadow levels are a factor 2 apart.
STILL_TRAVEL = 0.02
_TRAVEL_PATHS = ("location", "delta_location")


def _travel(idblock) -> float:
    """How far ``idblock``'s F-curves move it over the whole range (the largest span of a channel's keys and
    handles, which bound a Bezier curve); inf when they set anything but its place, or a driver does."""
    ad = idblock.animation_data
    if ad is None:
        return 0.0
    if any(d.data_path in _OBJECT_PATHS for d in ad.drivers):
        return float("inf")
    cb = compat.channelbag(idblock, create=False)
    span = 0.0
    for fc in (cb.fcurves if cb is not None else []):
        if fc.data_path not in _TRAVEL_PATHS:
            return float("inf")
        n = len(fc.keyframe_points)
        if n:
            ys = np.empty(2 * n, dtype=np.float64)
            for attr in ("co", "handle_left", "handle_right"):
                fc.keyframe_points.foreach_get(attr, ys)
                span = max(span, float(np.ptp(ys[1::2])))
    return span


def still(scene) -> bool:
    """True when what the view depends on stays put over the frame range: no object of ``scene`` is constrained
    or animated beyond ``STILL_TRAVEL`` of keyed travel (what is parented to a light does not count: rays step
    past it), the camera's lens is not animated and no marker switches the camera."""
    if any(m.camera is not None for m in scene.timeline_markers):
        return False
    cam = scene.camera
    if cam is not None and cam.type == "CAMERA" and animated_channels(cam.data)[1]:
        return False
    parts = set()  # what rays from the lights step past: their helpers and parts (a flame turned to the camera)
    for o in scene.objects:
        if o.type == "LIGHT":
            parts.update(o.children_recursive)
    return not any(len(o.constraints) or _travel(o) > STILL_TRAVEL for o in scene.objects if o not in parts)


_OBJECT_PATHS = ("location", "rotation_mode", "rotation_euler", "rotation_quaternion", "rotation_axis_angle",
                 "scale", "delta_location", "delta_rotation_euler", "delta_rotation_quaternion", "delta_scale")
_CAMERA_PATHS = ("type", "lens", "ortho_scale", "sensor_width", "sensor_height", "sensor_fit", "shift_x", "shift_y",
                 "clip_start", "clip_end")


def _round(v):
    return round(v, 5) if isinstance(v, float) else v


def _keys_digest(fc) -> str:
    """A digest of an F-curve's keys (frame, value, handles, interpolation): equal keys, equal digest. Read in
    bulk, so a light with hundreds of dancing-shadow keys costs microseconds, not milliseconds."""
    points = fc.keyframe_points
    n = len(points)
    co, left, right = (np.empty(2 * n, dtype=np.float32) for _ in range(3))
    interp = np.empty(n, dtype=np.int32)
    points.foreach_get("co", co)
    points.foreach_get("handle_left", left)
    points.foreach_get("handle_right", right)
    points.foreach_get("interpolation", interp)
    return hashlib.blake2b(co.tobytes() + left.tobytes() + right.tobytes() + interp.tobytes(),
                           digest_size=12).hexdigest()


def animated_channels(idblock) -> tuple[set, list]:
    """The (path, index) channels of ``idblock`` that F-curves or drivers set, and a digest of its F-curves'
    keys."""
    cb = compat.channelbag(idblock, create=False)
    curves = list(cb.fcurves) if cb is not None else []
    ad = idblock.animation_data
    drivers = list(ad.drivers) if ad is not None else []
    keys = sorted((fc.data_path, fc.array_index, _keys_digest(fc)) for fc in curves)
    keys += sorted((d.data_path, d.array_index, "driver") for d in drivers)
    return {(fc.data_path, fc.array_index) for fc in curves + drivers}, keys


def _state(idblock, paths, animation=None) -> list:
    """``idblock``'s values at ``paths`` that no F-curve or driver sets, and its animation's keys
    (``animation``: its :func:`animated_channels`, if already read): what it is over the whole range, whatever
    the current frame (an animated value changes from frame to frame)."""
    moved, keys = animation or animated_channels(idblock)
    out = [keys]
    for path in paths:
        v = getattr(idblock, path)
        if isinstance(v, (str, int, float, bool)):
            out.append(_round(v) if (path, 0) not in moved and (path, -1) not in moved else None)
        else:
            out.append([_round(x) if (path, i) not in moved else None for i, x in enumerate(v)])
    return out


_PASS: dict | None = None  # place() of each object during one upkeep pass (one_pass)


@contextlib.contextmanager
def one_pass():
    """Within it :func:`place` reads each object once: an upkeep pass (operators/eevee_watch.py) asks for the
    same places once a light for its view key and again for its near-wall check, and nothing it does moves an
    object."""
    global _PASS
    outer = _PASS is not None
    if not outer:
        _PASS = {}
    try:
        yield
    finally:
        if not outer:
            _PASS = None


def place(ob, seen: frozenset = frozenset()) -> list:
    """Where ``ob`` is over the frame range (:func:`_place`), once an object within :func:`one_pass`."""
    if _PASS is None or seen:
        return _place(ob, seen)
    key = ob.as_pointer()
    if key not in _PASS:
        _PASS[key] = _place(ob, seen)
    return _PASS[key]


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
    animation = [animated_channels(o) for o in chain]
    if not any(a[1] or len(o.constraints) for o, a in zip(chain, animation)):
        return [round(v, 4) for row in ob.matrix_world for v in row]
    seen = seen | {o.name for o in chain}

    def target(c):
        t = getattr(c, "target", None)
        if not isinstance(t, bpy.types.Object):
            return None
        return [t.name, getattr(c, "subtarget", ""), None if t.name in seen else place(t, seen)]

    return [[o.name, _state(o, _OBJECT_PATHS, a), [round(v, 4) for row in o.matrix_parent_inverse for v in row],
             [(c.type, c.name, target(c), round(c.influence, 4)) for c in o.constraints]]
            for o, a in zip(chain, animation)]


def view_key(scene, users) -> str:
    """What :func:`resolution_limit` depends on, as text: the camera, the render resolution and range, and
    where the light's users are (and the scene's shadow step count, which the halftone's exponent follows);
    frame-independent, so that a moving camera or light does not look changed on every frame (animated objects
    by their animation, :func:`place`)."""
    shot = _PASS.get(("shot", scene.as_pointer())) if _PASS is not None else None
    if shot is None:  # the same for every light of the scene: once a pass
        r, cam = scene.render, scene.camera
        shot = [r.resolution_x, r.resolution_y, r.resolution_percentage, r.pixel_aspect_x, r.pixel_aspect_y,
                scene.frame_start, scene.frame_end, scene.eevee.shadow_step_count]
        if cam is not None and cam.type == "CAMERA":
            shot += [cam.name, _state(cam.data, _CAMERA_PATHS), place(cam)]
        shot = repr(shot)[:-1]
        if _PASS is not None:
            _PASS[("shot", scene.as_pointer())] = shot
    return shot + "".join(", " + repr(place(u)) for u in users) + "]"


