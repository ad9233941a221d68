"""A torch in a studio's pipeline: copied with Shift+D, Alt+D or Ctrl+C / Ctrl+V, restricted by light and shadow
linking, linked from a library (plainly, as a collection instance or as a library override) and lit with other
lights of one fire that share its bake, it renders in EEVEE as in Cycles on the next render, with no button.

EEVEE renders are compared with the same scene with every LDRM light unticked (the plain lights), region by
region, as Cycles is: the map is energy-normalised, so each light's mean level is its plain light's."""

import math
import os

import bpy
import numpy as np
import pytest

import blender_helpers as bh
from test_eevee import eevee_settings

RES = (96, 32)        # three regions side by side, one light each
EEVEE_SAMPLES = 2
# EEVEE's LDRM level over its plain light's, per region. A light whose EEVEE helpers are missing (silenced,
# nothing in its place) renders at the other lights' spill only: 0.35 of the plain level was measured.
LEVEL_TOL = 0.15
LINKED_DARK = 0.02    # light reaching a wall that the light's receivers leave out, over its unlinked level
# EEVEE's wall where the ball's shadow falls, the ball excluded from the torch's shadows, over the same without
# the ball: the same objects cast the same shadows, but for the grain of 2 samples
SHADOW_LINK_TOL = 0.1
# A collection instance of the torch, SHIFT m along the room, against the torch itself moved there: the same
# objects in the same places (a twin left behind at the torch's own place differs by about half the picture).
SHIFT = 1.0
INSTANCE_TOL = 0.01
# A pasted torch against its own file, EEVEE, per region at EEVEE_SAMPLES (measured 0.977-1.000).
PASTE_TOL = 0.05
# A light that shares another light's bake against that light at its place and turn: the same map through the
# same helpers (EEVEE may draw them with another noise pattern, as for a pasted torch).
SHARED_TOL = {"cycles": 1e-3, "eevee": 0.05}


def _corridor(tmp_path):
    """A long room, the camera looking along its wall, one torch at the left third, set up for EEVEE."""
    scene = bpy.context.scene
    bh.cycles(scene, res=RES, samples=8, bounces=0)
    scene.frame_start = scene.frame_end = 1
    bh.add_box_room(half=(4.5, 1.0, 1.0), center=(0.0, 0.0, 1.0))
    bh.add_camera((0.0, -0.99, 1.0), (math.radians(90), 0.0, 0.0), lens=8.0)
    obj = bh.add_point_light(energy=200.0, location=(-3.0, 0.6, 1.0), radius=0.0)
    obj.data.ldrm.size = 16
    bh.bake_for_both_engines(obj, tmp_path / "corridor.blend")
    return scene, obj


def _thirds(px):
    lum = bh.luminance(px)
    w = lum.shape[1] // 3
    return np.array([lum[:, k * w:(k + 1) * w].mean() for k in range(3)])


def _ldrm_over_plain(tmp_path, scene, tag):
    lights = [la for la in bpy.data.lights if la.ldrm.enabled]
    on = _thirds(bh.render(tmp_path / f"{tag}_on.exr"))
    for la in lights:
        la.ldrm.enabled = False
    off = _thirds(bh.render(tmp_path / f"{tag}_off.exr"))
    for la in lights:
        la.ldrm.enabled = True
    return on / off


def _duplicate(obj, linked: bool):
    bh.select_only(obj)
    assert bpy.ops.object.duplicate(linked=linked) == {"FINISHED"}
    return bpy.context.active_object


def test_shift_d_and_alt_d_copies_render_in_eevee_as_in_cycles(ldrm, tmp_path):
    scene, obj = _corridor(tmp_path)
    helpers = ldrm.operators.eevee_helpers.EeveeHelpers
    copy = _duplicate(obj, linked=False)   # Shift+D: its own light data, the original's map
    copy.location.x = 0.0
    ldrm.operators.eevee_watch.update_scene(scene)  # what the next render does first
    assert {o.parent for o in helpers(copy.data).shell_objects()} == {copy}
    assert {o.parent for o in helpers(obj.data).shell_objects()} == {obj}
    twin = _duplicate(obj, linked=True)    # Alt+D: the same light data
    twin.location.x = 3.0
    assert copy.data is not obj.data and twin.data is obj.data
    assert ldrm.node_groups.light_tree.map_owner(copy.data) == obj.data.name
    eevee_settings(scene, res=RES, samples=EEVEE_SAMPLES)
    eevee = _ldrm_over_plain(tmp_path, scene, "eevee")  # render_pre brings the helpers up to date
    print(f"EEVEE LDRM / plain by region: {np.round(eevee, 3)}")
    assert len(helpers(obj.data).twins()) == 1 and len(helpers(obj.data).shell_objects()) == 4
    assert len(helpers(copy.data).shell_objects()) == 2
    assert helpers(copy.data).collection != helpers(obj.data).collection
    assert np.all(np.abs(eevee - 1.0) < LEVEL_TOL), eevee
    bh.cycles(scene, res=RES, samples=8, bounces=0)
    cycles = _ldrm_over_plain(tmp_path, scene, "cycles")
    print(f"Cycles LDRM / plain by region: {np.round(cycles, 3)}")
    assert np.all(np.abs(cycles - 1.0) < LEVEL_TOL), cycles


def test_a_shift_d_copy_gets_its_own_flicker_and_folder_on_its_next_bake(ldrm, tmp_path):
    """A Shift+D copy plays the original's map, in EEVEE too, through the original's re-bakes (which its Bake
    Folder does not block); its own first bake gives it a seed and folder of its own, the original's untouched."""
    scene, obj = _corridor(tmp_path)
    obj.data.ldrm.directory = "//shared_bake/"
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    folder = bpy.path.abspath("//shared_bake/")
    copy = _duplicate(obj, linked=False)
    assert copy.data.ldrm.seed == obj.data.ldrm.seed and copy.data.ldrm.directory == obj.data.ldrm.directory
    # until its own bake the copy plays the original's map, in EEVEE too: a re-bake of the original re-makes
    # the copy's helpers from the new map
    ldrm.operators.eevee_watch.update_scene(scene)  # the copy's own helpers, as by the next render
    helpers = ldrm.operators.eevee_helpers.EeveeHelpers

    def made_for(light):  # what a map gives the helpers: the twin's colour and power
        twin = helpers(light).twins()[0]
        return tuple(round(c, 6) for c in twin.color) + (round(twin.energy, 6),)

    before = made_for(obj.data)
    obj.data.ldrm.seed += 1
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert made_for(copy.data) == made_for(obj.data) != before  # (the original's own folder is no obstacle)
    hashes = ldrm.ldrm_addon.bake.load_manifest(folder)["files"]
    bh.select_only(copy)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert copy.data.ldrm.seed != obj.data.ldrm.seed
    assert ldrm.operators.common.bake_folder(copy.data) != ldrm.operators.common.bake_folder(obj.data)
    assert ldrm.node_groups.light_tree.map_owner(copy.data) is None
    assert ldrm.ldrm_addon.bake.load_manifest(folder)["files"] == hashes  # the original's bake is untouched
    assert obj.data.ldrm.image != copy.data.ldrm.image


def test_light_linking_is_honoured_in_eevee(ldrm, tmp_path):
    """The torch lights only a ball (its receiver collection), which the camera does not see: the walls get
    nothing, as in Cycles; unlinked again, they are lit as before."""
    scene, obj = _corridor(tmp_path)
    box = bh.add_uv_sphere("Ball", 0.3, bh.diffuse_material("Grey"), segments=16, rings=8, inward=False)
    box.location = (-3.0, 0.2, 0.6)
    box.visible_camera = False
    eevee_settings(scene, res=RES, samples=EEVEE_SAMPLES)
    unlinked = bh.luminance(bh.render(tmp_path / "unlinked.exr"))
    receivers = bpy.data.collections.new("Torch receivers")
    receivers.objects.link(box)
    obj.light_linking.receiver_collection = receivers
    linked = bh.luminance(bh.render(tmp_path / "linked.exr"))
    twin = next(o for o in obj.children if o.get("ldrm_eevee_shell") == "twin")
    assert twin.light_linking.receiver_collection == receivers
    walls = unlinked > 0.05 * unlinked.max()
    ratio = linked[walls].mean() / unlinked[walls].mean()
    print(f"EEVEE wall level with the light linked to the ball only: {ratio:.4f}")
    assert walls.mean() > 0.1 and ratio < LINKED_DARK
    obj.light_linking.receiver_collection = None
    again = bh.luminance(bh.render(tmp_path / "again.exr"))
    assert twin.light_linking.receiver_collection is None
    assert again[walls].mean() == pytest.approx(unlinked[walls].mean(), rel=0.05)


def test_shadow_linking_is_honoured_in_eevee(ldrm, tmp_path):
    """A ball the camera does not see, between the torch and the wall, shadows the wall in both engines; set to
    Exclude in the torch's shadow linking (its blocker collection) it casts no shadow from the torch in EEVEE,
    as in Cycles: the wall there is lit as without the ball."""
    scene, obj = _corridor(tmp_path)
    ball = bh.add_uv_sphere("Ball", 0.1, bh.diffuse_material("Grey"), segments=16, rings=8, inward=False)
    ball.location = (-3.0, 0.8, 1.0)
    ball.visible_camera = False
    lum = {}

    def shot(tag, engines=("cycles", "eevee")):
        for engine in engines:
            if engine == "cycles":
                bh.cycles(scene, res=RES, samples=8, bounces=0)
            else:
                eevee_settings(scene, res=RES, samples=EEVEE_SAMPLES)
            lum[tag, engine] = bh.luminance(bh.render(tmp_path / f"{tag}_{engine}.exr"))

    shot("shadowed")
    blockers = bpy.data.collections.new("Torch blockers")
    blockers.objects.link(ball)
    blockers.collection_objects[0].light_linking.link_state = "EXCLUDE"
    obj.light_linking.blocker_collection = blockers
    shot("left out")
    ball.hide_render = True
    shot("no ball", engines=("eevee",))
    shadow = lum["shadowed", "cycles"] < 0.5 * lum["left out", "cycles"]  # where Cycles drops the ball's shadow
    assert shadow.sum() >= 10
    dark = {e: lum["shadowed", e][shadow].mean() / lum["left out", e][shadow].mean() for e in ("cycles", "eevee")}
    lit = lum["left out", "eevee"][shadow].mean() / lum["no ball", "eevee"][shadow].mean()
    print(f"the ball's shadow, linked in over left out: Cycles {dark['cycles']:.3f}, EEVEE {dark['eevee']:.3f}; "
          f"EEVEE left out over without the ball: {lit:.4f}")
    assert dark["eevee"] < 0.5  # EEVEE does draw the ball's shadow while it is linked in
    assert lit == pytest.approx(1.0, abs=SHADOW_LINK_TOL)


def _shot_with_torch_from(lib, names, kind, tmp_path, id_type="Object"):
    """A new shot (a room and a camera of its own) with the library's torch objects (or, ``id_type``
    "Collection", its collection, not instanced) appended or linked, as File > Append / File > Link do."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    bh.add_box_room(half=(2.0, 1.0, 1.0), center=(0.0, 0.0, 1.0))
    bh.add_camera((0.0, -0.99, 1.0), (math.radians(90), 0.0, 0.0), lens=10.0)
    bh.save_blend(tmp_path / kind / "shot.blend")
    op = bpy.ops.wm.link if kind == "link" else bpy.ops.wm.append
    extra = {"instance_collections": False} if id_type == "Collection" else {}
    assert op(directory=f"{lib}/{id_type}/", files=[{"name": n} for n in names], **extra) == {"FINISHED"}
    return scene


def test_a_linked_torch_renders_as_the_appended_one_in_both_engines(ldrm, tmp_path):
    """The helpers hide themselves from Cycles (a driver on Disable in Renders), so a torch linked from a file
    saved with its EEVEE set-up, which the add-on cannot change, renders as the appended copy. Cycles used to see
    the halftone shell as an opaque caster there (5 % darker, speckled)."""
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    obj = bh.add_point_light(energy=200.0, location=(0.0, 0.6, 1.0), radius=0.06)
    obj.data.ldrm.size = 16
    lib = tmp_path / "lib" / "torch.blend"
    bh.bake_for_both_engines(obj, lib)
    assert any(o.get("ldrm_eevee_shell") == "shell" and o.modifiers for o in obj.children)  # the halftone
    scene.render.engine = bh.eevee_engine()
    bh.save_blend(lib)
    names = [o.name for o in bpy.data.objects]
    px = {}
    for kind in ("append", "link"):
        shot = _shot_with_torch_from(lib, names, kind, tmp_path)
        assert all(o.library is not None for o in shot.objects if o.name in names) == (kind == "link")
        bh.cycles(shot, res=RES, samples=8, bounces=0)
        px[kind, "cycles"] = bh.render(tmp_path / kind / "cycles.exr")
        if kind == "append":  # the reference: the same without any helper
            helpers = [o for o in shot.objects if "ldrm_eevee_shell" in o]
            for o in helpers:
                bh.hide_from_renders(o)
            px["none", "cycles"] = bh.render(tmp_path / kind / "cycles_none.exr")
            for o in helpers:
                bh._engine_driver(o).mute = False
        eevee_settings(shot, res=RES, samples=EEVEE_SAMPLES)
        px[kind, "eevee"] = bh.render(tmp_path / kind / "eevee.exr")
    for engine in ("cycles", "eevee"):
        diff = bh.rel_diff(px["link", engine], px["append", engine])
        print(f"{engine}: linked vs appended {diff:.2e}")
        assert diff < 1e-3
    assert bh.rel_diff(px["link", "cycles"], px["none", "cycles"]) < 1e-3  # Cycles sees no helper at all


def _stamp(block):
    """A helper's data as far as the EEVEE upkeep writes it: its custom properties and near-wall attribute."""
    attr = block.attributes.get("ldrm_near") if isinstance(block, bpy.types.Mesh) else None
    near = np.zeros(len(attr.data), dtype=np.float32) if attr is not None else np.zeros(0, dtype=np.float32)
    if attr is not None:
        attr.data.foreach_get("value", near)
    props = {k: block[k].to_list() if hasattr(block[k], "to_list") else block[k] for k in block.keys()}
    return repr(sorted(props.items())), near.tobytes()


def _torch_in_own_collection(scene):
    """A 6 cm torch (16-texel map) standing only in a collection of its own, "Torch Asset"; (collection, light)."""
    coll = bpy.data.collections.new("Torch Asset")
    scene.collection.children.link(coll)
    obj = bh.add_point_light(energy=200.0, location=(0.0, 0.6, 1.0), radius=0.06)
    scene.collection.objects.unlink(obj)
    coll.objects.link(obj)
    obj.data.ldrm.size = 16
    return coll, obj


def _both_engines(scene, path_stem, pool=None) -> dict:
    """The scene rendered in Cycles (RES, 8 samples, no bounces) and EEVEE (EEVEE_SAMPLES; ``pool``: its shadow
    pool size in MB), by engine."""
    bh.cycles(scene, res=RES, samples=8, bounces=0)
    out = {"cycles": bh.render(f"{path_stem}_cycles.exr")}
    eevee_settings(scene, res=RES, samples=EEVEE_SAMPLES)
    if pool is not None:
        scene.eevee.shadow_pool_size = pool
    out["eevee"] = bh.render(f"{path_stem}_eevee.exr")
    return out


def test_a_collection_instance_of_the_torch_renders_as_the_torch_in_both_engines(ldrm, tmp_path):
    """The torch's EEVEE helpers and flame plane stand in the collections that hold the torch, so a *Collection
    Instance* of its collection brings them along, and its collection excluded from the view layer shows them
    nowhere else: the instance renders as the torch itself, in EEVEE as in Cycles. Moved to another collection,
    the helpers follow by the next render."""
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    bh.add_box_room(half=(2.0, 1.0, 1.0), center=(0.0, 0.0, 1.0))
    bh.add_camera((0.0, -0.99, 1.0), (math.radians(90), 0.0, 0.0), lens=10.0)
    torch_coll, obj = _torch_in_own_collection(scene)
    obj.data.ldrm_flame.enabled = True
    obj.data.ldrm_flame.width, obj.data.ldrm_flame.height = 16, 32
    # a fixed fan: a camera-facing plane would turn towards the camera from the torch's own place, not the
    # instance's (Blender evaluates the instanced constraint there)
    obj.data.ldrm_flame.face_camera = False
    obj.data.ldrm_flame.planes = 2
    bh.bake_for_both_engines(obj, tmp_path / "shot.blend")
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    helpers = [o for o in obj.children if "ldrm_eevee_shell" in o or "ldrm_flame_plane" in o]
    assert len(helpers) == 4  # twin, shell, two flame planes
    assert all(o.name in torch_coll.objects for o in helpers)
    assert not ldrm.operators.common.in_master(obj)
    px = {}

    def render(tag):
        # EEVEE 4.5 carries its shadow pool over from an earlier render in the process that overflowed it
        # (another test's): the instance then came out 0.81-0.99 of the torch, and 1.000 alone or with a pool
        # of another size, which EEVEE allocates anew
        for engine, img in _both_engines(scene, tmp_path / tag, pool="1024").items():
            px[tag, engine] = img

    obj.location.x += SHIFT  # the reference: the torch itself where the instance will put it
    render("torch")
    obj.location.x -= SHIFT
    bpy.context.view_layer.layer_collection.children[torch_coll.name].exclude = True
    inst = bpy.data.objects.new("Torch Instance", None)
    inst.instance_type, inst.instance_collection = "COLLECTION", torch_coll
    inst.location.x = SHIFT
    scene.collection.objects.link(inst)
    render("instance")
    for engine in ("cycles", "eevee"):
        a, b = px["instance", engine], px["torch", engine]
        print(f"{engine}: collection instance against the torch: thirds {np.round(_thirds(a) / _thirds(b), 4)}, "
              f"difference {bh.rel_diff(a, b):.2e}")
        # the same objects in the same places; only the halftone's near-wall reach was found at the torch's own
        # place (0.7 m from the side wall there, 1.7 m here: beyond it)
        assert bh.rel_diff(a, b) < INSTANCE_TOL
    # the torch moves to another collection: its helpers follow by the next render, and leave the old one
    inst.instance_collection = None
    other = bpy.data.collections.new("Torch Asset 2")
    scene.collection.children.link(other)
    other.objects.link(obj)
    torch_coll.objects.unlink(obj)
    assert ("", "collections") in ldrm.operators.eevee_watch.update_scene(scene, collections=True)
    assert all(o.name in other.objects and o.name not in torch_coll.objects for o in helpers)
    assert ldrm.operators.eevee_watch.update_scene(scene, collections=True) == []  # once current, nothing


def test_a_torch_copied_and_pasted_into_another_file_renders_there_as_in_its_own(ldrm, tmp_path):
    """Ctrl+C of the torch's light in its file, Ctrl+V in another shot of the same room: by the next render the
    pasted light has EEVEE helpers of its own in that file and renders as in its own file, in both engines."""

    def room():
        scene = bpy.context.scene
        scene.frame_start = scene.frame_end = 1
        bh.add_box_room(half=(2.0, 1.0, 1.0), center=(0.0, 0.0, 1.0))
        bh.add_camera((0.0, -0.99, 1.0), (math.radians(90), 0.0, 0.0), lens=10.0)
        return scene


    scene = room()
    obj = bh.add_point_light(energy=200.0, location=(0.5, 0.6, 1.0), radius=0.06)
    obj.data.ldrm.size = 16
    bh.bake_for_both_engines(obj, tmp_path / "torch.blend")
    own = _both_engines(scene, tmp_path / "own")
    bh.select_only(obj)
    name = obj.name
    assert bpy.ops.view3d.copybuffer() == {"FINISHED"}
    bpy.ops.wm.read_homefile(use_empty=True)
    shot = room()
    bh.save_blend(tmp_path / "shot.blend")  # beside the torch's file: its //ldrm/ bake is the same folder
    assert bpy.ops.view3d.pastebuffer() == {"FINISHED"}
    pasted = bpy.data.objects[name]
    there = _both_engines(shot, tmp_path / "pasted")
    helpers = ldrm.operators.eevee_helpers.EeveeHelpers(pasted.data)
    assert helpers.in_scene(shot) and len(helpers.shell_objects()) == 2  # one twin, one shell: not doubled
    assert bh.rel_diff(there["cycles"], own["cycles"]) < 1e-3
    # EEVEE may draw the pasted helpers with another noise pattern (seen: a per-pixel difference of 0.19 at 2
    # samples, 0.07 at 16, what their square root predicts), at the same level: 0.977-1.000 by thirds
    thirds = _thirds(there["eevee"]) / _thirds(own["eevee"])
    print(f"eevee: pasted into another file against its own file, by thirds: {np.round(thirds, 4)}")
    assert thirds == pytest.approx(1.0, abs=PASTE_TOL)


def test_a_library_override_of_the_torch_renders_as_the_linked_one_and_follows_a_move(ldrm, tmp_path):
    """A torch kept in its own collection in a library file, linked into a shot and made a library override,
    renders as the plain link does, in both engines: its overridden helpers stand for the library's, never
    beside them. Moved, it renders in both engines as the appended torch moved the same way: its helpers take
    the shot's view in data of their own, which the shot keeps, and nothing linked changes."""
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    coll, obj = _torch_in_own_collection(scene)
    lib = tmp_path / "lib" / "torch.blend"
    bh.bake_for_both_engines(obj, lib)
    scene.render.engine = bh.eevee_engine()
    bh.save_blend(lib)
    name = coll.name
    px = {}

    def render(shot, tag):
        for engine, img in _both_engines(shot, tmp_path / tag).items():
            px[tag, engine] = img

    def torch_of(shot):
        return next(o for o in shot.objects if o.type == "LIGHT" and "ldrm_eevee_shell" not in o
                    and o.library is None)

    shot = _shot_with_torch_from(lib, [name], "link", tmp_path, "Collection")
    render(shot, "link")
    # what Object > Library Override > Make does, in the same shot
    linked = next(c for c in bpy.data.collections if c.library is not None and c.name == name)
    linked.override_hierarchy_create(shot, bpy.context.view_layer, do_fully_editable=True)
    shot.collection.children.unlink(linked)
    render(shot, "override")
    torch = torch_of(shot)

    def linked_helper_data():
        return [b for b in list(bpy.data.lights) + list(bpy.data.meshes)
                if b.library is not None and b.name.startswith(("LDRM EEVEE", "LDRM Shell"))]

    library_data = {b.name_full: _stamp(b) for b in linked_helper_data()}
    torch.location.x += SHIFT
    render(shot, "override moved")
    twins = [o for o in shot.objects if o.get("ldrm_eevee_shell") == "twin" and o.visible_get()]
    assert len(twins) == 1  # the override's own twin, not the library's beside it
    assert all(o.data.library is None for o in torch.children if "ldrm_eevee_shell" in o)  # their own copies
    assert len(library_data) == 2 and library_data == {b.name_full: _stamp(b) for b in linked_helper_data()}
    bh.save_blend(tmp_path / "shot.blend")  # the override keeps them
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "shot.blend"))
    shot, torch = bpy.context.scene, torch_of(bpy.context.scene)
    assert all(o.data.library is None for o in torch.children if "ldrm_eevee_shell" in o)
    # current, nothing to do; Blender 4.5 does not keep an override's light linking through a save, which the
    # upkeep gives back
    done = ldrm.operators.eevee_watch.update_scene(shot, collections=True)
    assert done == ([] if bpy.app.version >= (5, 0) else [("", "shadow links")])
    shot = _shot_with_torch_from(lib, [name], "append", tmp_path, "Collection")
    torch_of(shot).location.x += SHIFT
    render(shot, "append moved")
    for engine in ("cycles", "eevee"):
        diff = bh.rel_diff(px["override", engine], px["link", engine])
        print(f"{engine}: override against the plain link: {diff:.2e}")
        assert diff < 1e-3
    # moved, the override's helpers take the shot's shadow detail and near-wall reach in data of their own, as
    # the appended torch's do (the library's were fitted where it stood there: 1.00 / 1.20 / 1.10 by thirds)
    for engine in ("cycles", "eevee"):
        diff = bh.rel_diff(px["override moved", engine], px["append moved", engine])
        print(f"{engine}: the moved override against the moved append: {diff:.2e}, by thirds "
              f"{np.round(_thirds(px['override moved', engine]) / _thirds(px['append moved', engine]), 4)}")
        assert diff < 1e-3



def test_lights_of_one_fire_share_one_bake_in_both_engines(ldrm, tmp_path):
    """A light set to *Share Bake Of* another plays that light's map: Bake LDRM on it bakes the other light, once,
    into that light's folder, and a re-bake with a new seed reaches both by the next render. In both engines
    the sharing light renders as the baked light would at its place and turn; a map attached to it is its own."""
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    bh.add_box_room(half=(2.0, 1.0, 1.0), center=(0.0, 0.0, 1.0))
    bh.add_camera((0.0, -0.99, 1.0), (math.radians(90), 0.0, 0.0), lens=10.0)
    fire = bh.add_point_light("Fire", energy=200.0, location=(-1.0, 0.6, 1.0), radius=0.06)
    fire.data.ldrm.size = 16
    bh.bake_for_both_engines(fire, tmp_path / "fire.blend")
    ember = bh.add_point_light("Ember", energy=200.0, location=(1.0, 0.5, 0.9), radius=0.06)
    ember.rotation_euler = (0.4, 0.0, 1.2)
    ember.data.ldrm.share_bake = fire.data  # plays the fire's map at once
    assert ember.data.ldrm.enabled and ember.data.ldrm.projection == fire.data.ldrm.projection
    bh.select_only(ember)
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    common = ldrm.operators.common
    folder = {la: common.bake_folder(la) for la in (fire.data, ember.data)}
    fire.data.ldrm.seed += 1
    assert bpy.ops.ldrm.bake() == {"FINISHED"}  # with the Ember active: the Fire's map is baked
    assert os.path.isfile(os.path.join(folder[fire.data], "ldrm_0001.exr"))
    assert not os.path.exists(folder[ember.data])
    assert ember.data.ldrm.projection == fire.data.ldrm.projection
    px = {}

    def shot(tag, on):
        for light, energy in ((fire.data, 200.0 * (on is fire)), (ember.data, 200.0 * (on is ember))):
            light.energy = energy
        for engine, img in _both_engines(scene, tmp_path / tag).items():
            px[tag, engine] = img

    shot("ember", ember)
    fire.location, fire.rotation_euler = ember.location.copy(), ember.rotation_euler.copy()
    shot("fire there", fire)
    for engine in ("cycles", "eevee"):
        diff = bh.rel_diff(px["ember", engine], px["fire there", engine])
        print(f"{engine}: the sharing light against the baked light at its place: {diff:.2e}, by thirds "
              f"{np.round(_thirds(px['ember', engine]) / _thirds(px['fire there', engine]), 4)}, level "
              f"{np.round(_thirds(px['ember', engine]), 4)}")
        assert diff < SHARED_TOL[engine] and _thirds(px["ember", engine])[2] > 0.05
    from test_flame_autosize import _draw

    props, text = _draw(ldrm.ui.LDRM_PT_light, ember.data, scene)  # the panel says whose bake it plays
    assert "share_bake" in props and "Plays the bake of 'Fire'" in text
    assert "Map: frames 1-1" in text  # the shared bake's status
    # a map attached to the sharing light is its own: it no longer shares the fire's bake
    bh.select_only(ember)
    assert bpy.ops.ldrm.attach(filepath=os.path.join(folder[fire.data], "ldrm_0001.exr")) == {"FINISHED"}
    assert ember.data.ldrm.share_bake is None and ember.data.ldrm.projection != fire.data.ldrm.projection
