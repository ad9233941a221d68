"""Small helpers the operators share: finding LDRM lights and resolving bake folders."""

from __future__ import annotations

import os

import bpy

from ..ldrm_addon import naming
from ..ldrm_addon.errors import BakeIOError, CancelledError, LdrmError, ParameterError


def is_point_light(obj) -> bool:
    return obj is not None and obj.type == "LIGHT" and obj.data.type == "POINT"


def active_point_light(context):
    obj = context.active_object
    if obj is None or obj.type != "LIGHT":
        raise ParameterError("select a point light first (the active object is not a light)")
    if obj.data.type != "POINT":
        raise ParameterError(f"'{obj.name}' is a {obj.data.type.lower()} light; LDRM needs a point light "
                             f"(change its type to Point in Light Properties)")
    return obj


def light_users(light, scene=None) -> list:
    """The objects using ``light`` (in ``scene`` if given, else in the whole file), in name order: every linked
    duplicate of a light gets its own dancing shadows, flame fan and EEVEE helpers."""
    objs = scene.objects if scene is not None else bpy.data.objects
    return sorted((o for o in objs if o.data is light), key=lambda o: o.name)


def remove_unused(blocks) -> None:
    """Delete every data block in ``blocks`` that nothing uses any more (helpers' lights, meshes, actions,
    materials, node groups), from the ``bpy.data`` collection it belongs to."""
    kinds = ((bpy.types.Light, "lights"), (bpy.types.Mesh, "meshes"), (bpy.types.Action, "actions"),
             (bpy.types.Material, "materials"), (bpy.types.NodeTree, "node_groups"),
             (bpy.types.Collection, "collections"), (bpy.types.Image, "images"))
    for block in list(dict.fromkeys(b for b in blocks if b is not None)):
        if block.users:
            continue
        for kind, name in kinds:
            if isinstance(block, kind):
                getattr(bpy.data, name).remove(block)
                break


def ldrm_light_objects(scene, only_enabled=True) -> list:
    """Point-light objects of ``scene`` with LDRM enabled, one per light data block (in name order)."""
    seen, out = set(), []
    for obj in sorted(scene.objects, key=lambda o: o.name):
        if is_point_light(obj) and (obj.data.ldrm.enabled or not only_enabled) and obj.data not in seen:
            seen.add(obj.data)
            out.append(obj)
    return out


def bake_source(light):
    """The light whose bake ``light`` plays: its *Share Bake Of* light (followed to one that bakes its own),
    else itself. Raises ParameterError for lights that share each other's bake."""
    seen = [light]
    while light.ldrm.share_bake is not None:
        light = light.ldrm.share_bake
        if light in seen:
            if len(seen) == 1:
                raise ParameterError(f"'{light.name}' is set to share its own bake; clear its Share Bake Of")
            raise ParameterError(f"lights {', '.join(repr(la.name) for la in seen)} share each other's bake; "
                                 f"clear Share Bake Of on one of them")
        seen.append(light)
    return light


def sharers(source) -> list:
    """The lights that play ``source``'s bake (*Share Bake Of*, directly or through another), in name order."""
    out = []
    for la in bpy.data.lights:
        if la is source or la.type != "POINT" or getattr(la, "ldrm", None) is None or la.ldrm.share_bake is None:
            continue
        try:
            if bake_source(la) is source:
                out.append(la)
        except ParameterError:
            continue
    return sorted(out, key=lambda la: la.name)


def bake_objects(scene, objs) -> list:
    """The light objects whose bakes ``objs`` need, once each: a light that shares another light's bake stands
    for that light (an object of ``scene`` using it)."""
    out = []
    for obj in objs:
        source = bake_source(obj.data)
        if source is not obj.data:
            user = next((o for o in sorted(scene.objects, key=lambda o: o.name) if o.data is source), None)
            if user is None:
                raise ParameterError(f"'{obj.name}' shares the bake of '{source.name}', which no object of scene "
                                     f"'{scene.name}' uses; link an object of '{source.name}' into the scene, "
                                     f"or clear Share Bake Of")
            obj = user
        if obj.data not in [o.data for o in out]:
            out.append(obj)
    return out


def _raw_folder(light) -> str:
    return light.ldrm.directory or naming.default_light_folder(light.name)


def absolute_folder(raw: str, what: str, setting: str) -> str:
    """``raw`` (a folder setting, maybe '//'-relative) as an absolute path; a relative one needs a saved file."""
    if raw.startswith("//") and not bpy.data.filepath:
        raise BakeIOError(f"save the blend file first: {what} to a folder relative to it ({raw}); or set an "
                          f"absolute {setting}")
    return os.path.normpath(bpy.path.abspath(raw))


def claim_own_bake(light) -> list[str]:
    """Before a light's bake: a light that still plays another light's map (a Shift+D copy) gets a flicker and
    a folder of its own, so it never looks like or writes into the original: a seed no other LDRM light uses,
    and its default Bake Folder (//ldrm/<its name>/) if its folder is another light's. Returns what changed,
    for the report."""
    from ..node_groups.light_tree import map_owner

    if map_owner(light) is None or light.ldrm.share_bake is not None:
        return []
    others = [la for la in bpy.data.lights if la != light and getattr(la, "ldrm", None) is not None
              and la.type == "POINT" and (la.ldrm.enabled or la.ldrm.projection is not None)]
    done = []
    used = {la.ldrm.seed for la in others}
    if light.ldrm.seed in used:
        light.ldrm.seed = next(k for k in range(len(used) + 1) if k not in used)
        done.append(f"seed {light.ldrm.seed}")
    mine = os.path.normcase(os.path.normpath(bpy.path.abspath(_raw_folder(light))))
    if light.ldrm.directory and any(os.path.normcase(os.path.normpath(bpy.path.abspath(_raw_folder(la)))) == mine
                                    for la in others):
        light.ldrm.directory = ""
        done.append(f"bake folder {naming.default_light_folder(light.name)}")
    return done


def bake_folder(light) -> str:
    """Absolute bake folder of ``light``: its Bake Folder, or //ldrm/<light name>/."""
    raw = _raw_folder(light)
    path = absolute_folder(raw, "the bake goes", "Bake Folder")
    for other in bpy.data.lights:
        if other == light or getattr(other, "ldrm", None) is None or not other.ldrm.enabled:
            continue
        if other.ldrm.share_bake is not None or (other.ldrm.projection is not None
                                                 and other.ldrm.projection == light.ldrm.projection):
            continue  # it bakes nothing of its own (it shares a bake, or is a copy still playing this map)
        if os.path.normcase(os.path.normpath(bpy.path.abspath(_raw_folder(other)))) == os.path.normcase(path):
            raise BakeIOError(f"lights '{light.name}' and '{other.name}' would bake into the same folder "
                              f"{raw}; rename one of them or give one its own Bake Folder")
    return path


def scene_frames(scene) -> tuple[int, int]:
    return scene.frame_start, scene.frame_end


HELPERS = "LDRM Helpers"
HELPERS_TAG = "ldrm_helpers"


def helpers_collection(scene) -> bpy.types.Collection:
    """The one collection that holds the helpers LDRM makes for its lights (EEVEE spots, flame fans), each in a
    sub-collection, linked once into ``scene``: the outliner shows one "LDRM Helpers" entry, collapsed out of the
    way, beside the artist's own collections (the helpers are also parented to their light)."""
    coll = next((c for c in bpy.data.collections if c.get(HELPERS_TAG)), None)
    if coll is None:
        coll = bpy.data.collections.new(HELPERS)
        coll[HELPERS_TAG] = True
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def link_helper_collection(scene, coll) -> None:
    """Put ``coll`` (one light's helpers) under :func:`helpers_collection`, and nowhere else in ``scene``."""
    parent = helpers_collection(scene)
    if coll.name in scene.collection.children:
        scene.collection.children.unlink(coll)
    if coll.name not in parent.children:
        parent.children.link(coll)


def in_master(obj) -> bool:
    """``obj`` is linked into a scene's own (master) collection, not only into collections of the file."""
    return any(c.is_embedded_data for c in obj.users_collection)


def follow_user_collections(helper, user, own, keep_own: bool = True) -> bool:
    """Put ``helper`` (an EEVEE helper or flame plane parented to ``user``) in every collection of the file that
    holds ``user``, and in ``own`` (its collection of helpers) where ``keep_own``, and in no other: a
    *Collection Instance* of the torch's collection then brings the torch's helpers along, and nothing else
    shows them where the torch's collection is excluded. Linked and overridden collections (a library's, whose
    content its own file decides) are left alone. True if it changed anything."""
    wanted = {c for c in user.users_collection if not c.is_embedded_data}
    if keep_own and own is not None:
        wanted.add(own)
    changed = False
    for c in wanted:
        if _editable(c) and helper.name not in c.objects:
            c.objects.link(helper)
            changed = True
    for c in helper.users_collection:
        if c not in wanted and not c.is_embedded_data and _editable(c):
            c.objects.unlink(helper)
            changed = True
    return changed


def _editable(coll) -> bool:
    """Objects can be linked into and unlinked from ``coll``: it is neither linked from a library nor a library
    override."""
    return coll.library is None and coll.override_library is None


def place_helper_collection(scene, coll, users) -> bool:
    """Link ``coll`` (one light's EEVEE helpers) under "LDRM Helpers" when one of ``users`` stands in the scene's
    own collection; else nowhere in ``scene`` (the helpers are in their torch's collections,
    :func:`follow_user_collections`). True if it changed anything."""
    if not _editable(coll):
        return False
    parent = next((c for c in bpy.data.collections if c.get(HELPERS_TAG)), None)
    if not users or any(in_master(u) for u in users):
        if parent is not None and coll.name in parent.children and coll.name not in scene.collection.children:
            return False
        link_helper_collection(scene, coll)
        return True
    changed = False
    for c in (parent, scene.collection):
        if c is not None and coll.name in c.children:
            c.children.unlink(coll)
            changed = True
    return changed


def drop_empty_helpers_collection() -> None:
    """Remove the helpers collection once nothing is left in it."""
    coll = next((c for c in bpy.data.collections if c.get(HELPERS_TAG)), None)
    if coll is not None and not coll.children and not coll.objects:
        bpy.data.collections.remove(coll)


class PointLightPoll:
    """``poll`` of the operators that act on the active point light."""

    @classmethod
    def poll(cls, context):
        if not is_point_light(context.active_object):
            cls.poll_message_set("Select a point light")
            return False
        return True


class LdrmLightsPoll:
    """``poll`` of the operators that act on the active point light or, with *All LDRM Lights*, on every one."""

    @classmethod
    def poll(cls, context):
        if context.scene is None:
            cls.poll_message_set("Needs a scene (run it from a window or with a scene in the context)")
            return False
        if not is_point_light(context.active_object) and not ldrm_light_objects(context.scene):
            cls.poll_message_set("Select a point light, or enable LDRM on one")
            return False
        return True


class ModalBake:
    """``execute`` (runs to the end: scripts, the command line) and ``invoke``/``modal`` (a progress bar, a few
    frames per timer tick, Esc cancels) for a bake operator. The operator provides ``_start(context)``,
    ``_advance(budget_s) -> bool`` (work for about that long; True while work remains), ``_abort()``,
    ``_summary() -> str``, ``_total() -> int`` and ``_done() -> int`` (frames, for the progress bar). Whatever
    happens, the previous bake stays in place until a complete new one replaces it (the engine's staging swap),
    and the frames written so far stay staged, so baking again resumes."""

    CANCELLED = "bake cancelled; the previous bake is unchanged, and baking again resumes"
    _timer = None

    def execute(self, context):
        try:
            self._start(context)
            while self._advance(1.0):
                pass
        except LdrmError as exc:
            self._abort()
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except BaseException:
            self._abort()
            raise
        self.report({"INFO"}, self._summary())
        return {"FINISHED"}

    def invoke(self, context, event):
        try:
            self._start(context)
        except LdrmError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, max(1, self._total()))
        self._timer = wm.event_timer_add(0.01, window=context.window)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _end(self, context) -> None:
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()

    def modal(self, context, event):
        if event.type == "ESC":
            self._abort()
            self._end(context)
            self.report({"WARNING"}, str(CancelledError(self.CANCELLED)))
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            more = self._advance(0.1)
        except LdrmError as exc:
            self._abort()
            self._end(context)
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except BaseException:
            self._abort()
            self._end(context)
            raise
        context.window_manager.progress_update(self._done())
        if more:
            return {"RUNNING_MODAL"}
        self._end(context)
        self.report({"INFO"}, self._summary())
        return {"FINISHED"}

    def cancel(self, context):
        self._abort()
        self._end(context)
