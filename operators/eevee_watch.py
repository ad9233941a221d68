"""Keep every light's EEVEE helpers current without a button: whatever the artist changes, EEVEE shows the same
light as Cycles on the next render.

What the helpers copy from the point light goes stale when the artist changes something Blender owns, where the
add-on has no property update to hook: the light's energy or colour, its radius or shadow settings, the EEVEE
method or spot count, and (for the shadow shell's twin) the camera, the render resolution and range, or where
the light stands. :func:`update_scene` finds what changed and does the least that brings EEVEE back in line:

* energy, colour or strength (``EeveeHelpers.power_changed``), the method or spot count, or, for the shell, a
  copied setting (the shell's size follows the radius): a re-fit (``eevee.refresh``, what *Set Up EEVEE* does);
* another copied setting (``EeveeHelpers.settings_changed``): the spots and twins copy it again;
* the view (``eevee_shell.view_changed``): the twins get the new view's shadow detail (``refresh_view``);
* the collections that hold a light object (:func:`follow_collections`, in the interface only after a
  collection changed): its helpers and flame planes stand in the same ones, so a collection instance brings them;
* the render engine: in EEVEE the artist's other lights ignore the shells (``eevee_links.relink_shadows``: a fill
  light or the sun would cast a shell's shadow), links removed again for other engines (Cycles pays for any
  blocker set). The helpers themselves render only in EEVEE by construction
  (``eevee_helpers.render_only_in_eevee``), nothing toggled at render time, so linked helpers behave too.

When it runs:

* in the interface, ``depsgraph_update_post`` notes that something the upkeep follows changed
  (:func:`follows`: a light, a camera, an empty, an action, a collection, a helper, or the scene's render
  settings; not a selection, a mesh or a material) and a timer runs :func:`update_scene` once
  nothing has changed for ``QUIET_S`` (a camera drag refreshes once, at the end). Data may not change inside the
  depsgraph callback itself, and a timer runs on the main thread. Opening a file, undo and redo always
  refresh;
* before every render when Blender runs without a window (command line, render farm, the ``bpy`` module), in
  ``render_pre``: there timers never run, and the render runs on the main thread, so changing data before it is
  safe. In the interface ``render_pre`` runs on the render job's thread, where changing data is not; the timer
  has done the work by then.

The add-on preference *Keep EEVEE Up to Date* (on by default) switches the re-making off; the panel then says
what is stale and *Set Up EEVEE* brings it back. The helpers' light linking still follows. What the upkeep changed is printed on the console and, in the interface,
is an undo step of its own ("LDRM EEVEE upkeep"). A file that is up to date is not changed by opening it.
"""

from __future__ import annotations

import time

import bpy
from bpy.app.handlers import persistent

from .. import compat
from ..ldrm_addon.errors import LdrmError
from . import eevee, eevee_shell, eevee_view
from .common import (follow_user_collections, in_master, light_users, link_helper_collection,
                     place_helper_collection)
from .eevee_helpers import SHELL_TAG, SPOT_TAG, EeveeHelpers
from .eevee_links import relink_shadows
from .flame_fan import PLANE_TAG, flames_collection

QUIET_S = 0.3  # seconds without a change before the interface refreshes (one refresh per drag, not per step)

_last_change = 0.0
_collections_changed = True  # a collection changed since the helpers last followed their torches
_scene_seen: dict[int, tuple] = {}  # scene_state() of each scene at its last pass in the interface

# Object types the upkeep never reads unless they carry a helper's tag: geometry. A torch parented to one, or
# constrained to it, is itself in the depsgraph's updates when it moves.
GEOMETRY_TYPES = frozenset(("MESH", "CURVE", "CURVES", "SURFACE", "META", "FONT", "POINTCLOUD", "VOLUME",
                            "GREASEPENCIL", "GPENCIL", "LATTICE", "ARMATURE"))


def needs_refit(light, scene=None) -> bool:
    """True when ``light``'s helpers must be rebuilt, not only re-synced: its power or method changed, the spot
    count, an object started or stopped using the light (a linked duplicate), the helpers are not in ``scene``
    (a Shift+D copy has none of its own yet; a pasted light's collection is linked nowhere), or, for the shell,
    the radius or
    shadow clip start (its size follows them) or, in ``scene``, the shadow step count asks for the other kind of
    shell or the halftone's near-wall correction is of another version (``eevee_shell.kind_changed``)."""
    helpers = EeveeHelpers(light)
    built = helpers.built_method()
    if helpers.power_changed() or built != eevee.method_of(light) or not helpers.hide_themselves():
        return True
    users = len(light_users(light))
    if scene is not None and not helpers.in_scene(scene):
        return True  # pasted or appended with a collection that no scene shows, or a copy's borrowed one
    if built == "SPOTS":
        return len(helpers.spots()) != users * light.ldrm.eevee_spots
    shells = helpers.shell_objects()
    # the shell's size follows the radius and the shadow clip start (eevee_shell.half_size), which the twin copies
    sized = {(d.shadow_soft_size, d.shadow_buffer_clip_start) for d in helpers.twins()}
    if len(shells) != 2 * users or sized != {(light.shadow_soft_size, light.shadow_buffer_clip_start)}:
        return True
    return scene is not None and eevee_shell.kind_changed(light, scene)


def follow_collections(scene) -> int:
    """Every helper (EEVEE helpers, flame planes) of the scene's local LDRM lights in the collections that hold
    its light object, and in no other (``common.follow_user_collections``); returns how many changed."""
    n = 0
    flames = flames_collection()
    lights = []
    for u in [o for o in scene.objects if o.type == "LIGHT" and o.library is None and o.data is not None
              and o.data.type == "POINT" and SHELL_TAG not in o]:
        for h in u.children:
            if PLANE_TAG in h:
                n += follow_user_collections(h, u, flames, keep_own=in_master(u))
            elif SHELL_TAG in h or SPOT_TAG in h:
                n += follow_user_collections(h, u, EeveeHelpers(u.data).collection)
        lights.append(u.data)
    for light in dict.fromkeys(lights):
        coll = EeveeHelpers(light).collection
        if coll is not None and light.ldrm.eevee_active:
            n += place_helper_collection(scene, coll, light_users(light))
    return n


def _point_lights(scene) -> list:
    """The point light data of ``scene``'s objects, once each."""
    return [la for la in dict.fromkeys(o.data for o in scene.objects if o.type == "LIGHT" and o.data is not None)
            if la.type == "POINT"]


def update_scene(scene, refresh: bool = True, collections: bool = False) -> list[tuple[str, str]]:
    """Bring the EEVEE helpers of every enabled LDRM light in ``scene`` up to date and render them only in EEVEE;
    returns (light name, what was done) for each thing done: "refit", "settings", "view", "shown" (an older
    set-up's collection shown again: :meth:`EeveeHelpers.show_collection`), "shadow links", or "failed: <why>" (a
    light whose map cannot be read keeps its helpers; the others are still updated). Writes nothing that is
    already so, so an up-to-date file stays unmodified. Without ``refresh`` (the preference *Keep EEVEE Up to
    Date* off) only the helpers' linking follows; nothing is re-made. With ``collections`` the helpers follow
    their torch into the collections that hold it (:func:`follow_collections`, "collections"). Each object's
    place is read once a pass (``eevee_view.one_pass``)."""
    with eevee_view.one_pass():
        return _update_scene(scene, refresh, collections)


def _update_scene(scene, refresh: bool = True, collections: bool = False) -> list[tuple[str, str]]:
    """:func:`update_scene` itself."""
    done = []
    try:
        if collections and follow_collections(scene):
            done.append(("", "collections"))
    except RuntimeError as exc:  # a collection Blender refuses to change: the rest of the upkeep still runs
        done.append(("", f"failed: the helpers could not follow their torch's collections ({exc})"))
    # the lights first: a re-fit replaces helper objects, so scene.objects must not be walked while it runs
    lights = _point_lights(scene)
    for light in [la for la in lights if la.ldrm.enabled and la.ldrm.eevee_active and la.library is not None]:
        # linked from a library: its helpers were made in that file and come with it; only a shot that does not
        # show their collection yet gets it, under its own "LDRM Helpers" (local data)
        helpers = EeveeHelpers(light)
        if helpers.collection is not None and not helpers.in_scene(scene):
            link_helper_collection(scene, helpers.collection)
            done.append((light.name, "linked helpers shown"))
        # a library override of it: its overridden helpers take the shot's view in data of their own
        for torch in [o for o in scene.objects if o.data is light and o.override_library is not None
                      and SHELL_TAG not in o] if refresh else []:
            try:
                if eevee_shell.refresh_override_view(torch, scene):
                    done.append((torch.name, "view"))
            except RuntimeError as exc:  # data Blender refuses to change in this override
                done.append((torch.name, f"failed: its helpers could not take the shot's view ({exc})"))
    if done:  # again: an override's helpers may have replaced their own data above
        lights = _point_lights(scene)
    for light in [la for la in lights if la.ldrm.enabled and la.ldrm.eevee_active and la.library is None]:
        helpers = EeveeHelpers(light)
        try:
            if not refresh:
                pass
            elif needs_refit(light, scene):
                if eevee.refresh(light, scene):
                    done.append((light.name, "refit"))
            else:  # both, when both changed: the next render must not wait for another pass
                if helpers.settings_changed():
                    helpers.copy_settings()
                    done.append((light.name, "settings"))
                if eevee_shell.refresh_view(light, scene):
                    done.append((light.name, "view"))
        except LdrmError as exc:  # e.g. a map file deleted since: the panel's Update button reports it too
            done.append((light.name, f"failed: {exc}"))
        if helpers.show_collection():  # an older set-up's collection, hidden from Cycles; the helpers do it now
            done.append((light.name, "shown"))
    if lights:
        changed, own = relink_shadows(eevee=scene.render.engine == compat.EEVEE)
        if changed:
            done.append(("", "shadow links"))
        done += [(name, "failed: it has its own shadow linking (a blocker collection), so the LDRM shells shadow "
                        "it in EEVEE; add the 'LDRM Shell' objects to that collection, set to Exclude")
                 for name in own]
    return done


_reported: set[tuple[str, str]] = set()


def enabled() -> bool:
    """The add-on preference *Keep EEVEE Up to Date* (preferences.py; on when the preferences cannot be read: the
    add-on is not enabled)."""
    addon = bpy.context.preferences.addons.get(__package__.rpartition(".")[0])
    return addon is None or bool(addon.preferences.keep_eevee_current)


def _update_logged(scene, refresh: bool = True, collections: bool = True) -> bool:
    """:func:`update_scene`, printing what it did and each failure once (the timer may meet the same missing map
    many times); True if it changed anything."""
    done = update_scene(scene, refresh, collections)
    changed = [(name, what) for name, what in done if not what.startswith("failed")]
    if changed:
        print("LDRM: EEVEE brought up to date: " + ", ".join(f"{name} ({what})" if name else what
                                                             for name, what in changed))
    for name, what in done:
        if what.startswith("failed") and (name, what) not in _reported:
            _reported.add((name, what))
            print(f"LDRM: EEVEE for {name} could not be updated ({what[8:]})")
    return bool(changed)


def _tick():
    """Timer: refresh once the interface has been quiet for QUIET_S."""
    wait = QUIET_S - (time.monotonic() - _last_change)
    if wait > 0.0:
        return wait
    global _collections_changed
    collections, _collections_changed = _collections_changed, False
    wm = bpy.context.window_manager
    for win in (wm.windows if wm is not None else []):
        with bpy.context.temp_override(window=win):  # the window gives the scene and view layer
            _scene_seen[win.scene.as_pointer()] = scene_state(win.scene)
            if _update_logged(win.scene, enabled(), collections) and bpy.ops.ed.undo_push.poll():
                bpy.ops.ed.undo_push(message="LDRM EEVEE upkeep")
    return None


def scene_state(scene) -> tuple:
    """What the upkeep reads from ``scene`` itself (its render engine, resolution, frame range, shadow step count,
    camera and camera markers, and how many objects it has), so that a scene update that changed none of it (a
    selection, the current frame) asks for no pass."""
    r = scene.render
    return (r.engine, r.resolution_x, r.resolution_y, r.resolution_percentage, r.pixel_aspect_x, r.pixel_aspect_y,
            scene.frame_start, scene.frame_end, scene.eevee.shadow_step_count,
            scene.camera.as_pointer() if scene.camera is not None else 0, len(scene.objects),
            tuple((m.frame, m.camera.as_pointer() if m.camera is not None else 0)
                  for m in scene.timeline_markers if m.camera is not None))


def follows(depsgraph) -> bool:
    """True when one of ``depsgraph``'s updates may need the upkeep: a light or a camera (object or data), an
    empty (an instancer, a parent), an action (keys), a collection, an LDRM helper or flame plane, or a scene
    whose :func:`scene_state` differs from its last pass's. Geometry, materials, images, node groups and a scene
    update that changed nothing followed (a selection) need none: a torch moved through its
    parent or a constraint is an update of its own."""
    for u in depsgraph.updates:
        idb = u.id.original if u.id is not None else None
        if idb is None:
            continue
        if isinstance(idb, bpy.types.Object):
            if idb.type not in GEOMETRY_TYPES or SHELL_TAG in idb or SPOT_TAG in idb or PLANE_TAG in idb:
                return True
        elif isinstance(idb, bpy.types.Scene):
            if scene_state(idb) != _scene_seen.get(idb.as_pointer()):
                return True
        elif isinstance(idb, (bpy.types.Light, bpy.types.Camera, bpy.types.Action, bpy.types.Collection)):
            return True
    return False


def note_change() -> bool:
    """Something changed in the interface: (re)start the quiet period and make sure the timer will run. Returns
    whether the timer is waiting (only while some light has EEVEE helpers)."""
    global _last_change
    if not any(la.ldrm.eevee_active for la in bpy.data.lights):
        return False
    _last_change = time.monotonic()
    if not bpy.app.timers.is_registered(_tick):
        bpy.app.timers.register(_tick, first_interval=QUIET_S)
    return True


@persistent
def _on_depsgraph_update(scene, depsgraph=None):
    global _collections_changed
    if not bpy.app.background:  # without a window no timer runs; render_pre does the work there
        if depsgraph is None:
            note_change()
            return
        if any(isinstance(u.id, bpy.types.Collection) for u in depsgraph.updates):
            _collections_changed = True  # an object moved between collections, or a collection changed
        if follows(depsgraph):
            note_change()


@persistent
def _on_render_pre(scene, depsgraph=None):
    if bpy.app.background:
        _update_logged(scene, enabled())


@persistent
def _on_load_post(*_args):
    """A file saved stale (by hand, or by an older LDRM) is brought up to date in the interface too; so is the
    file after an undo or redo step (which may restore helpers of another state than the lights')."""
    _scene_seen.clear()
    _on_depsgraph_update(None)


_HANDLERS = (("depsgraph_update_post", _on_depsgraph_update), ("render_pre", _on_render_pre),
             ("load_post", _on_load_post), ("undo_post", _on_load_post), ("redo_post", _on_load_post))


def register():
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        for h in [h for h in handlers if getattr(h, "__name__", "") == fn.__name__ and
                  getattr(h, "__module__", "") == fn.__module__]:
            handlers.remove(h)  # a reload must not leave the old copy behind
        handlers.append(fn)


def unregister():
    if bpy.app.timers.is_registered(_tick):
        bpy.app.timers.unregister(_tick)
    for name, fn in _HANDLERS:
        handlers = getattr(bpy.app.handlers, name)
        if fn in handlers:
            handlers.remove(fn)
