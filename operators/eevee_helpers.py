"""A light's EEVEE helpers as one object (:class:`EeveeHelpers`): the tags that mark them, where they live, what
they are, the point light's silenced influence, their visibility per engine, and their removal.

EEVEE ignores light node trees, so an LDRM light shows there through helpers parented to every object using the
light: a twin light inside a shell (operators/eevee_shell.py) or a spot cluster (operators/eevee_spots.py), in
one collection per light under "LDRM Helpers". Both engines stay right without a switch, drivers or handlers:

* the point light's EEVEE-only *Influence* factors (diffuse, specular, transmission, volume) are 0: EEVEE adds
  nothing for it, while Cycles ignores those factors and renders the projected map exactly;
* every helper light has a light node tree whose Emission strength is 0: Cycles honours light node trees and
  adds nothing for it; EEVEE ignores node trees and renders it. The shell's Cycles material is a Transparent BSDF.

Removing the helpers deletes every object with its data, action, material, node group and blocker collection,
and puts the four factors back to the values saved when they were made: the light's RNA properties are then
exactly what they were. Every custom property the helpers carry is named here.
"""

from __future__ import annotations

import bpy
import numpy as np

from .. import compat
from ..node_groups import halftone
from .common import drop_empty_helpers_collection, light_users, place_helper_collection, remove_unused

# ----- custom properties on the helpers (objects and their data) -------------------------------------------------
SHELL_TAG = "ldrm_eevee_shell"      # twin and shell objects and their data: "twin" or "shell"
SPOT_TAG = "ldrm_eevee_spot"        # spot objects and their data: the spot's index in the cluster
SETTINGS_KEY = "ldrm_settings_key"  # spot and twin data: the point light's COPIED values they were given
NEEDS_SHADOW = "ldrm_needs_shadow"  # spot data: False when nothing in its cone is shadowed
KIND_KEY = "ldrm_shell_kind"        # twin data and shell meshes: "halftone" or "transparent"
HALF_KEY = "ldrm_shell_half"        # twin data: the shell's half-size it was built with
LIMIT_KEY = "ldrm_resolution_limit"  # twin data: the shadow resolution limit the view asks for (0: none)
VIEW_KEY = "ldrm_view_key"          # twin data: the camera, resolution and light places it came from
NEAR_KEY = "ldrm_near_version"      # halftone mesh: the version of the near-wall correction its cells carry
NEAR_PLACE = "ldrm_near_place"      # halftone mesh: where the light's users were when that correction was found
ENGINE_HIDDEN = "ldrm_hidden_for_engine"  # helper collection hidden for other engines by an older set-up
LINK_TAG = "ldrm_shadow_link"       # blocker collections made for shadow linking (operators/eevee_links.py)

FACTORS = ("diffuse_factor", "specular_factor", "transmission_factor", "volume_factor")
# Light settings a helper light copies from its point light, so shadows and colour handling match.
COPIED = ("shadow_soft_size", "use_shadow", "use_soft_falloff", "use_shadow_jitter", "shadow_jitter_overblur",
          "shadow_filter_radius", "shadow_maximum_resolution", "use_absolute_resolution",
          "shadow_buffer_clip_start", "exposure", "normalize", "use_temperature", "temperature")
# What the helpers were made for (``ldrm.eevee_solved``): energy, colour and strength.
POWER_FIELDS = 5


def silence_node_tree(data) -> None:
    """Give helper light ``data`` a light node tree of Emission strength 0: Cycles honours it and adds nothing
    for the helper; EEVEE ignores it and renders the light."""
    tree = compat.ensure_light_tree(data)
    emit = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission"), None)
    if emit is None:
        emit = tree.nodes.new("ShaderNodeEmission")
    emit.inputs["Strength"].default_value = 0.0
    compat.set_light_tree_enabled(data, True, emit.outputs["Emission"])


def key_power(data, frames, energy, colour, action) -> None:
    """Give helper light ``data`` frame ``frames[0]``'s energy and colour and, over several frames, key both per
    frame in ``action`` with constant interpolation: frame f shows exactly frame f's map, as the light tree
    shows exactly frame f's file."""
    data.energy, data.color = float(energy[0]), tuple(colour[0])
    if len(frames) < 2:
        return
    fr = np.asarray(frames, dtype=np.float64)
    compat.write_keys(data, "energy", 0, fr, energy, "CONSTANT", group="LDRM EEVEE", action=action)
    for ch in range(3):
        compat.write_keys(data, "color", ch, fr, colour[:, ch], "CONSTANT", group="LDRM EEVEE", action=action)


def render_only_in_eevee(ob) -> None:
    """Hide helper ``ob`` from every render engine but EEVEE by a driver on its *Disable in Renders*: the active
    scene's render engine as an enum index, which is 0 for EEVEE (Blender's first engine) and more for any
    other. No Python expression (it runs with auto-run off) and nothing changed at render time, so linked,
    appended and instanced helpers stay out of Cycles too: Cycles treats the halftone, an opaque shadow caster
    for EEVEE, as opaque, and pays for the twins' shadow links."""
    fc = ob.driver_add("hide_render")
    fc.driver.type = "SUM"
    var = fc.driver.variables[0] if len(fc.driver.variables) else fc.driver.variables.new()
    var.name, var.type = "engine", "CONTEXT_PROP"
    target = var.targets[0]
    target.context_property, target.data_path = "ACTIVE_SCENE", "render.engine"


def renders_only_in_eevee(ob) -> bool:
    """``ob`` carries the :func:`render_only_in_eevee` driver."""
    ad = ob.animation_data
    fc = ad.drivers.find("hide_render") if ad is not None else None
    return fc is not None and fc.driver.type == "SUM" and len(fc.driver.variables) == 1 and \
        fc.driver.variables[0].type == "CONTEXT_PROP" and fc.driver.variables[0].targets[0].data_path == \
        "render.engine"


def settings_key(light) -> str:
    """The point light's settings its EEVEE helpers copy (``COPIED``), as text."""
    return repr([getattr(light, name) for name in COPIED])


def sync_twin(twin, light) -> None:
    """The twin's own shadow settings on top of the point light's: always shadowed; filtered soft shadows under
    the opaque halftone, jitter under the transparent shell; the shadow detail of the view (operators/eevee_view.py)
    unless the light's own limit is coarser."""
    twin.use_shadow = True
    # the halftone shell is opaque: filtered soft shadows draw its pages once a frame (jitter redraws them every
    # sample); the transparent shell needs jitter (filtered soft shadows darken partial transparency)
    twin.use_shadow_jitter = twin.get(KIND_KEY) != "halftone"
    twin.shadow_jitter_overblur = 0.0
    limit = float(twin.get(LIMIT_KEY, 0.0))  # from the view (resolution_limit); the light's own if coarser
    own = light.shadow_maximum_resolution if light.use_absolute_resolution else 0.0
    if limit > own:
        twin.use_absolute_resolution = True
        twin.shadow_maximum_resolution = limit
    else:  # the light's own (again, when a refresh finds a finer view than before)
        twin.use_absolute_resolution = light.use_absolute_resolution
        twin.shadow_maximum_resolution = light.shadow_maximum_resolution


class EeveeHelpers:
    """The EEVEE helpers of one point light (``bpy.types.Light`` with LDRM settings)."""

    def __init__(self, light):
        self.light = light

    # ----- what there is ----------------------------------------------------------------------------------
    @property
    def collection(self):
        return self.light.ldrm.eevee_collection

    @property
    def active(self) -> bool:
        """The light is set up for EEVEE (its influence is silenced while LDRM is ticked)."""
        return bool(self.light.ldrm.eevee_active)

    def users(self) -> list:
        return light_users(self.light)

    def _mine(self, o) -> bool:
        """``o`` is a helper of this light: parented to an object using it (a Shift+D copy of the light shares
        the original's collection pointer until its own helpers are made; the original's stay the original's)."""
        return o.parent is not None and o.parent.data is self.light

    def shell_objects(self) -> list:
        """The twin and shell objects."""
        coll = self.collection
        return [o for o in coll.objects if SHELL_TAG in o and self._mine(o)] if coll is not None else []

    def twins(self) -> list:
        """The twins' light data (one data block shared by every user's twin)."""
        return list(dict.fromkeys(o.data for o in self.shell_objects() if o.type == "LIGHT"))

    def shell_meshes(self) -> list:
        return list(dict.fromkeys(o.data for o in self.shell_objects() if o.type == "MESH"))

    def spots(self) -> list:
        """The spot objects, by parent and index."""
        coll = self.collection
        if coll is None:
            return []
        return sorted((o for o in coll.objects if SPOT_TAG in o and self._mine(o)),
                      key=lambda o: (o.parent.name, int(o[SPOT_TAG])))

    def light_datas(self) -> list:
        """The light data of the spots and twins: what copies the point light's settings."""
        return list(dict.fromkeys([o.data for o in self.spots()] + self.twins()))

    def shares_collection(self) -> bool:
        """Another light points at this light's helper collection (it, or this light, is a Shift+D copy)."""
        coll = self.collection
        return coll is not None and any(la is not self.light and getattr(la, "ldrm", None) is not None and
                                        la.ldrm.eevee_collection == coll for la in bpy.data.lights)

    def in_scene(self, scene) -> bool:
        """The helpers are part of ``scene``: their collection is, or (a torch in collections of its own, see
        ``common.follow_user_collections``) their objects are, or (a library override of the torch) overrides of
        them are. A pasted or appended light brings its collection along, linked nowhere."""
        coll = self.collection
        if coll is None:
            return False
        if any(c == coll for c in scene.collection.children_recursive):
            return True
        first = next(iter(coll.objects), None)
        if first is not None and scene.objects.get(first.name) == first:
            return True
        # a library override of the torch: its overridden helpers, parented to the override, stand for them
        return any((SHELL_TAG in o or SPOT_TAG in o) and o.parent is not None and o.parent.data == self.light
                   for o in scene.objects)

    def built_method(self) -> str | None:
        """"SHELL", "SPOTS", or None when nothing is built."""
        if self.shell_objects():
            return "SHELL"
        return "SPOTS" if self.spots() else None

    # ----- the point light's own part ---------------------------------------------------------------------
    def power(self) -> tuple:
        light = self.light
        return (light.energy, *light.color, light.ldrm.strength)

    def power_changed(self) -> bool:
        """The light's energy, colour or strength changed since its helpers were made (animated ones are
        followed by the helpers' keys, so only static values can go stale)."""
        if not self.active:
            return False
        light = self.light
        animated = [compat.find_fcurve(light, "energy", 0) is not None] + [
            compat.find_fcurve(light, "color", c) is not None for c in range(3)] + [False]
        return any(abs(a - b) > 1e-6 * max(1.0, abs(a))
                   for a, b, anim in zip(self.power(), self.light.ldrm.eevee_solved, animated) if not anim)

    def settings_changed(self) -> bool:
        """A setting the helper lights copy (radius, shadow, resolution, ...) changed since they copied it."""
        key = settings_key(self.light)
        return any(d.get(SETTINGS_KEY) != key for d in self.light_datas())

    def copy_settings(self, datas=None) -> int:
        """Copy the point light's shadow and colour-handling settings to its helper lights (no re-fit needed); a
        spot with nothing to shadow stays shadowless; a twin then gets its own shadow settings on top
        (:func:`sync_twin`). Returns how many were written."""
        light = self.light
        datas = self.light_datas() if datas is None else datas
        key = settings_key(light)
        for d in datas:
            for name in COPIED:
                setattr(d, name, getattr(light, name))
            d[SETTINGS_KEY] = key
            d.use_shadow = light.use_shadow and bool(d.get(NEEDS_SHADOW, True))
            for name, v in zip(FACTORS, light.ldrm.eevee_saved_factors):
                setattr(d, name, v)
            if d.get(SHELL_TAG) == "twin":
                sync_twin(d, light)
        return len(datas)

    # ----- making room, showing, hiding, removing ---------------------------------------------------------
    def prepare(self, scene) -> bpy.types.Collection:
        """Silence the point light in EEVEE (saving its factors once), remove any old helpers and return the
        light's helper collection, linked under "LDRM Helpers" in ``scene``."""
        light, s = self.light, self.light.ldrm
        if not s.eevee_active:
            s.eevee_saved_factors = [getattr(light, f) for f in FACTORS]
            for f in FACTORS:
                setattr(light, f, 0.0)
            s.eevee_active = True
        self.remove_objects()
        coll = s.eevee_collection
        if coll is None or self.shares_collection():
            coll = bpy.data.collections.new(f"LDRM EEVEE {light.name}")
            s.eevee_collection = coll
        place_helper_collection(scene, coll, self.users())
        return coll

    def made(self) -> None:
        """Record what the helpers were made for and show or hide them by the LDRM checkbox."""
        self.light.ldrm.eevee_solved = self.power()
        self.follow_checkbox()

    def follow_checkbox(self) -> None:
        """Unticked, the light is a plain point light in EEVEE too (helpers hidden, factors back); ticked, the
        helpers show and the point light is silenced in EEVEE again."""
        s = self.light.ldrm
        coll = s.eevee_collection
        if not s.eevee_active or coll is None:
            return
        coll.hide_render = coll.hide_viewport = not s.enabled
        if ENGINE_HIDDEN in coll:  # shown or hidden for the engine again by the upkeep, from here
            del coll[ENGINE_HIDDEN]
        for f, v in zip(FACTORS, s.eevee_saved_factors):
            setattr(self.light, f, v if not s.enabled else 0.0)

    def hide_themselves(self) -> bool:
        """Every helper hides itself from other engines (:func:`render_only_in_eevee`); False for helpers made
        before that, which must be made again."""
        return all(renders_only_in_eevee(o) for o in self.shell_objects() + self.spots())

    def show_collection(self) -> bool:
        """A collection that an older set-up hid from other engines' renders (marked ``ENGINE_HIDDEN``) is
        shown again: the helpers hide themselves now. True if it changed anything."""
        coll = self.collection
        if coll is None or not coll.get(ENGINE_HIDDEN):
            return False
        del coll[ENGINE_HIDDEN]
        coll.hide_render = not self.light.ldrm.enabled
        return True

    def remove_objects(self) -> bool:
        """Delete every helper object with its data, actions, materials, node groups and blocker collections;
        True if there were shells (their shadow links must be made again)."""
        coll = self.collection
        if coll is None:
            return False
        had_shell = bool(self.shell_objects())
        datas, actions, mats, groups, links = [], [], [], [], []
        # this light's helpers, and helpers whose parent is gone
        for o in [o for o in coll.objects if (SHELL_TAG in o or SPOT_TAG in o) and (o.parent is None or
                                                                                   self._mine(o))]:
            datas.append(o.data)
            groups += [m.node_group for m in o.modifiers if m.type == "NODES" and m.node_group is not None
                       and m.node_group.get(halftone.OWNER_KEY)]
            if o.type == "LIGHT":
                blockers = o.light_linking.blocker_collection
                if blockers is not None and blockers.get(LINK_TAG):
                    links.append(blockers)
            bpy.data.objects.remove(o)
        for d in dict.fromkeys(datas):
            if isinstance(d, bpy.types.Light) and d.animation_data is not None and d.animation_data.action:
                actions.append(d.animation_data.action)
            if isinstance(d, bpy.types.Mesh):
                mats += [m for m in d.materials if m is not None]
        # data first: a removed light no longer uses its action, a removed mesh its material
        remove_unused(datas + actions + mats + groups + links)
        return had_shell

    def remove(self) -> bool:
        """Remove the helpers and restore the point light exactly; False if it had none."""
        s = self.light.ldrm
        if not s.eevee_active and s.eevee_collection is None:
            return False
        self.remove_objects()
        coll = s.eevee_collection
        if coll is not None and not any(True for _ in coll.all_objects) and not coll.children and \
                not self.shares_collection():
            bpy.data.collections.remove(coll)
            drop_empty_helpers_collection()
        if s.eevee_active:
            for f, v in zip(FACTORS, s.eevee_saved_factors):
                setattr(self.light, f, v)
        for name in ("eevee_active", "eevee_saved_factors", "eevee_collection", "eevee_solved"):
            s.property_unset(name)
        return True
