"""The operators as a script (or the command line) runs them: bake, attach and dancing shadows.

bpy.ops turns an operator's error report into RuntimeError in background mode, so a failure is asserted as
RuntimeError with the message the user would see.
"""

import hashlib
import os
import shutil

import bpy
import numpy as np
import pytest

import blender_helpers as bh

UV_GROUP = "LDRM Cube Atlas UV"
JITTER_TOL = 1e-5          # keyframes are float32; offsets are about 0.1, so float32 rounding is ~1e-8
PANO = (32, 16)            # the smallest panorama that still tells two maps apart
SEQ_FRAME_ERR_MAX = 1e-3   # render of the right frame / engine sample: float rounding only (see test_projection)
SEQ_OTHER_FACTOR = 10.0    # the neighbouring frames must be at least this much further from the render


def _hashes(folder):
    return {n: hashlib.sha256(open(os.path.join(folder, n), "rb").read()).hexdigest()
            for n in sorted(os.listdir(folder))}


def _light_scene(tmp_path, name="Torch", frames=(1, 3), save=True, size=16):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frames
    obj = bh.add_point_light(name=name, location=(0.0, 0.0, 0.0))
    obj.data.ldrm.size = size
    if save:
        bh.save_blend(tmp_path / "scene.blend")
    return scene, obj


def _state(light):
    """Everything a repeated bake or attach must not multiply."""
    tree = light.node_tree
    return {"groups": sorted(g.name for g in bpy.data.node_groups),
            "images": sorted(i.name for i in bpy.data.images if i.type != "RENDER_RESULT"),
            "nodes": sorted(n.name for n in tree.nodes), "links": len(tree.links)}


def _proj_group(light):
    return bpy.data.node_groups[f"LDRM Cubemap Projection ({light.name})"]


def _tex(light):
    return _proj_group(light).nodes["LDRM Map"]


def _pano_value(tmp_path, obj, name, frame=1):
    """The map's value per pixel as the light projects it (render on / a new plain light's render), tiny
    panorama."""
    on = bh.render(tmp_path / f"{name}_on.exr", frame)
    off = bh.render_plain(tmp_path / f"{name}_off.exr", obj, frame)
    return on / off


# ----- get-or-create ---------------------------------------------------------------------------------------

def test_bake_and_attach_twice_duplicate_nothing(ldrm, tmp_path):
    scene, obj = _light_scene(tmp_path)
    light = obj.data
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    first = _state(light)
    assert first["groups"] == sorted([UV_GROUP, f"LDRM Cubemap Projection ({light.name})"]), first
    assert first["images"] == [f"LDRM {light.name}"], first
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert _state(light) == first
    path = str(tmp_path / "ldrm" / light.name / "ldrm_0002.exr")
    for _ in range(2):
        assert bpy.ops.ldrm.attach(filepath=path) == {"FINISHED"}
        assert _state(light) == first
    for _ in range(2):
        assert bpy.ops.ldrm.attach(filepath=path, mode="SINGLE") == {"FINISHED"}
        assert _state(light) == first
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert _state(light) == first


def test_bake_folder_frames_manifest_and_relative_path(ldrm, tmp_path):
    scene, obj = _light_scene(tmp_path, frames=(2, 5))
    light = obj.data
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    folder = tmp_path / "ldrm" / light.name
    want = {f"ldrm_{f:04d}.exr" for f in range(2, 6)} | {"manifest.json"}
    assert set(os.listdir(folder)) == want
    assert sorted(os.listdir(tmp_path / "ldrm")) == [light.name], "staging or old folders were left behind"
    manifest = ldrm.ldrm_addon.bake.load_manifest(folder)
    assert manifest["frames"] == {"first": 2, "last": 5, "count": 4}
    hashes = _hashes(folder)
    assert {e["file"]: e["sha256"] for e in manifest["files"]} == {k: v for k, v in hashes.items()
                                                                  if k != "manifest.json"}
    img = light.ldrm.image
    assert img.filepath.startswith("//"), img.filepath
    assert os.path.normpath(bpy.path.abspath(img.filepath)) == str(folder / "ldrm_0002.exr")
    assert img.source == "SEQUENCE"
    iu = _tex(light).image_user
    assert (iu.frame_start, iu.frame_duration, iu.frame_offset) == (2, 4, 1)
    assert (light.ldrm.baked_first, light.ldrm.baked_last) == (2, 5)
    assert ldrm.node_groups.light_tree.is_projecting(light) and light.ldrm.enabled


def test_all_lights_bakes_every_enabled_ldrm_point_light(ldrm, tmp_path):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 2
    objs = {}
    for name, kind, enabled in (("A", "POINT", True), ("B", "POINT", True), ("Plain", "POINT", False),
                                ("Spot", "SPOT", True)):
        light = bpy.data.lights.new(name, kind)
        light.ldrm.enabled, light.ldrm.size = enabled, 8
        objs[name] = bpy.data.objects.new(name, light)
        scene.collection.objects.link(objs[name])
    bh.select_only(objs["Plain"])
    bh.save_blend(tmp_path / "scene.blend")
    assert bpy.ops.ldrm.bake(all_lights=True) == {"FINISHED"}
    assert sorted(os.listdir(tmp_path / "ldrm")) == ["A", "B"]
    for name in ("A", "B"):
        light = objs[name].data
        assert ldrm.node_groups.light_tree.is_projecting(light) and light.ldrm.image is not None
        assert _tex(light).image == light.ldrm.image
    assert objs["Plain"].data.ldrm.image is None and not ldrm.node_groups.light_tree.is_attached(objs["Plain"].data)
    assert [g.name for g in bpy.data.node_groups].count(UV_GROUP) == 1
    assert len(bpy.data.node_groups) == 3


# ----- errors ------------------------------------------------------------------------------------------------

def test_bake_refuses_a_spot_light(ldrm, tmp_path):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 2
    spot = bpy.data.objects.new("Spot", bpy.data.lights.new("Spot", "SPOT"))
    scene.collection.objects.link(spot)
    bh.select_only(spot)
    bh.save_blend(tmp_path / "scene.blend")
    # No LDRM light at all: poll refuses, and says why.
    with pytest.raises(RuntimeError, match="(?i)point light"):
        bpy.ops.ldrm.bake()
    # With an LDRM light elsewhere poll lets it through; execute still refuses the active spot light.
    other = bh.add_point_light("Other")
    other.data.ldrm.enabled = True
    bh.select_only(spot)
    with pytest.raises(RuntimeError, match="(?i)point light"):
        bpy.ops.ldrm.bake()
    assert not (tmp_path / "ldrm").exists()
    assert spot.data.ldrm.image is None and not ldrm.node_groups.light_tree.is_attached(spot.data)


def test_bake_of_an_unsaved_file_asks_to_save(ldrm, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a relative //ldrm/ would otherwise land in the working folder
    _light_scene(tmp_path, save=False)
    assert bpy.data.filepath == ""
    with pytest.raises(RuntimeError, match="(?i)save"):
        bpy.ops.ldrm.bake()
    assert os.listdir(tmp_path) == []


def test_attach_errors_are_clear(ldrm, tmp_path):
    from ldrm_addon.imageio import write_image

    _light_scene(tmp_path, save=False)
    square = tmp_path / "square.exr"
    write_image(square, np.ones((40, 40, 3), np.float32))
    with pytest.raises(RuntimeError, match="3 x 2"):
        bpy.ops.ldrm.attach(filepath=str(square))
    with pytest.raises(RuntimeError, match="does not exist"):
        bpy.ops.ldrm.attach(filepath=str(tmp_path / "missing.exr"))
    assert bpy.context.active_object.data.ldrm.image is None
    assert "LDRM Torch" not in bpy.data.images


# ----- a failed bake keeps the last good one ---------------------------------------------------------------

def test_failed_bake_keeps_the_last_good_bake(ldrm, tmp_path, monkeypatch):
    scene, obj = _light_scene(tmp_path, frames=(1, 4))
    light = obj.data
    bh.cycles(scene, res=PANO, samples=1)
    bh.add_uv_sphere("Sphere", 3.0, bh.diffuse_material(), segments=24, rings=12)
    bh.add_camera((0, 0, 0), bh.PANO_ROTATION, pano=True)
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    folder = tmp_path / "ldrm" / light.name
    good = _hashes(folder)
    good_state = (light.ldrm.image.filepath, _tex(light).image.name, light.ldrm.baked_first,
                  light.ldrm.baked_last, _state(light))
    before = bh.render(tmp_path / "before.exr", 2)

    light.ldrm.seed = 7  # a committed re-bake would change every frame's hash

    # 1. The disk fails part-way, after two of four frames.
    engine_bake = ldrm.ldrm_addon.bake
    real_write, calls = engine_bake.write_image, []

    def failing_write(path, *a, **kw):
        calls.append(path)
        if len(calls) > 2:
            raise ldrm.ldrm_addon.errors.BakeIOError(f"disk full while writing {path}")
        return real_write(path, *a, **kw)

    monkeypatch.setattr(engine_bake, "write_image", failing_write)
    with pytest.raises(RuntimeError, match="disk full"):
        bpy.ops.ldrm.bake()
    monkeypatch.undo()
    assert len(calls) == 3, "the failure was meant to come part-way through the bake"

    # 2. Parameters that do not validate.
    light.ldrm.t_min, light.ldrm.t_max = 3000.0, 1500.0
    with pytest.raises(RuntimeError, match="t_min"):
        bpy.ops.ldrm.bake()

    assert _hashes(folder) == good
    # Only the hidden staging folder of the interrupted bake is left, holding the two frames it finished
    # (kept so that baking again resumes); no swap folder, nothing else.
    assert sorted(os.listdir(tmp_path / "ldrm")) == [f".{light.name}.partial", light.name]
    staged = sorted(p for p in os.listdir(tmp_path / "ldrm" / f".{light.name}.partial") if p.endswith(".exr"))
    assert staged == ["ldrm_0001.exr", "ldrm_0002.exr"]
    assert (light.ldrm.image.filepath, _tex(light).image.name, light.ldrm.baked_first, light.ldrm.baked_last,
            _state(light)) == good_state
    after = bh.render(tmp_path / "after.exr", 2)
    assert np.array_equal(before, after), "the light no longer shows the previous bake"


# ----- versioned node groups ---------------------------------------------------------------------------------

def _age(group):
    """Make ``group`` look like one saved by an older ldrm: version 0 and a node the current build lacks."""
    group["ldrm_version"] = 0
    group.nodes.new("ShaderNodeMath").name = "Junk"


def _assert_current(ldrm, light, state):
    proj = ldrm.node_groups.projection
    uv, pg = bpy.data.node_groups[UV_GROUP], _proj_group(light)
    assert _state(light) == state
    assert "Junk" not in uv.nodes and "Junk" not in pg.nodes
    assert uv["ldrm_version"] == proj.UV_VERSION and pg["ldrm_version"] == proj.PROJECTION_VERSION
    assert pg.nodes["Atlas UV"].node_tree == uv
    assert light.node_tree.nodes["LDRM Projection"].node_tree == pg
    assert _tex(light).image == light.ldrm.image


@pytest.mark.parametrize("rerun", ["bake", "attach"])
def test_outdated_groups_are_rebuilt_in_place(ldrm, tmp_path, rerun):
    scene, obj = _light_scene(tmp_path)
    light = obj.data
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    state = _state(light)
    pointers = (bpy.data.node_groups[UV_GROUP].as_pointer(), _proj_group(light).as_pointer())
    _age(bpy.data.node_groups[UV_GROUP])
    _age(_proj_group(light))
    if rerun == "bake":
        assert bpy.ops.ldrm.bake() == {"FINISHED"}
    else:
        assert bpy.ops.ldrm.attach(filepath=str(tmp_path / "ldrm" / light.name / "ldrm_0001.exr")) == {"FINISHED"}
    _assert_current(ldrm, light, state)
    assert (bpy.data.node_groups[UV_GROUP].as_pointer(), _proj_group(light).as_pointer()) == pointers, \
        "a new group was made instead of rebuilding the old one in place"


def test_reopened_file_rebakes_without_duplicates(ldrm, tmp_path):
    scene, obj = _light_scene(tmp_path)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    state = _state(obj.data)
    _age(bpy.data.node_groups[UV_GROUP])  # an older ldrm saved this file
    bpy.ops.wm.save_mainfile()
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "scene.blend"))
    obj = bpy.data.objects["Torch"]
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    _assert_current(ldrm, obj.data, state)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    _assert_current(ldrm, obj.data, state)


def test_upgrading_the_shared_group_keeps_other_lights_working(ldrm, tmp_path):
    # The atlas-UV group is shared by every LDRM light. Rebuilding it for one light must not cut the links
    # inside another light's projection group (that light would then project nothing useful until re-baked).
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    a, b = bh.add_point_light("A"), bh.add_point_light("B")
    for o in (a, b):
        o.data.ldrm.enabled, o.data.ldrm.size = True, 8
    bh.save_blend(tmp_path / "scene.blend")
    assert bpy.ops.ldrm.bake(all_lights=True) == {"FINISHED"}

    def links(light):
        return sorted((lk.from_node.name, lk.from_socket.identifier, lk.to_node.name, lk.to_socket.identifier)
                      for lk in _proj_group(light).links)

    def sizes(light):
        node = _proj_group(light).nodes["Atlas UV"]
        return node.inputs["Face Size"].default_value, node.inputs["Border"].default_value

    b_links = links(b.data)
    assert len(b_links) == 3 and sizes(b.data) == (8, 1)
    _age(bpy.data.node_groups[UV_GROUP])
    bh.select_only(a)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    uv = bpy.data.node_groups[UV_GROUP]
    assert uv["ldrm_version"] == ldrm.node_groups.projection.UV_VERSION
    assert links(b.data) == b_links, "light B's projection group lost links when the shared group was rebuilt"
    assert sizes(b.data) == (8, 1), "light B's atlas layout was reset when the shared group was rebuilt"


# ----- dancing shadows ---------------------------------------------------------------------------------------

def _channelbag(obj):
    from bpy_extras import anim_utils

    ad = obj.animation_data
    return anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)


def _curves(obj, path):
    return [fc for fc in _channelbag(obj).fcurves if fc.data_path == path]


def _expected_offsets(ldrm, obj, scene):
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    s = obj.data.ldrm
    fps = scene.render.fps / scene.render.fps_base
    return frames, ldrm.ldrm_addon.jitter.shadow_offsets(frames, fps, s.jitter_amplitude, s.jitter_speed,
                                                         ldrm.operators.jitter.object_seed(obj))


def _delta_over_frames(obj, scene, frames):
    out = []
    for f in frames:
        scene.frame_set(int(f))
        out.append(tuple(obj.delta_location))
    return np.array(out)


def test_dancing_shadows_are_keyframes_around_the_rest_position(ldrm, tmp_path):
    scene, obj = _light_scene(tmp_path, frames=(1, 24), save=False)
    rest = (1.0, -2.0, 1.5)
    obj.location = rest
    obj.data.ldrm.jitter_amplitude, obj.data.ldrm.jitter_speed = 0.1, 2.0
    obj.rotation_euler = (0.0, 0.0, 0.0)
    obj.keyframe_insert("rotation_euler", frame=1)
    obj.rotation_euler = (0.0, 0.0, 1.0)
    obj.keyframe_insert("rotation_euler", frame=24)

    frames, want = _expected_offsets(ldrm, obj, scene)
    assert np.abs(want).max() > 0.02, "the expected wander is too small to test anything"
    for run in range(2):  # re-running replaces the keys instead of adding to them
        assert bpy.ops.ldrm.shadow_jitter() == {"FINISHED"}
        assert len(_curves(obj, "delta_location")) == 3, f"run {run + 1}"
        assert len(_curves(obj, "rotation_euler")) == 3, "the user's rotation keys were touched"
        assert all(len(fc.keyframe_points) == len(frames) for fc in _curves(obj, "delta_location"))
        got = _delta_over_frames(obj, scene, frames)
        err = float(np.abs(got - want).max())
        assert err <= JITTER_TOL, f"run {run + 1}: delta_location differs from shadow_offsets by {err:.2e}"
        assert tuple(obj.location) == pytest.approx(rest, abs=0.0), "the rest position moved"
    scene.frame_set(24)
    assert obj.rotation_euler[2] == pytest.approx(1.0)
    assert len(obj.animation_data.drivers) == 0
    assert obj.data.animation_data is None or len(obj.data.animation_data.drivers) == 0

    obj.data.ldrm.jitter_amplitude = 0.0
    assert bpy.ops.ldrm.shadow_jitter() == {"FINISHED"}
    assert _curves(obj, "delta_location") == []
    assert len(_curves(obj, "rotation_euler")) == 3
    assert np.abs(_delta_over_frames(obj, scene, frames)).max() == 0.0
    assert tuple(obj.location) == pytest.approx(rest, abs=0.0)


def test_bake_makes_every_user_of_the_light_dance_on_its_own_path(ldrm, tmp_path):
    scene, obj = _light_scene(tmp_path, frames=(1, 6))
    obj.data.ldrm.jitter_amplitude = 0.1
    twin = bpy.data.objects.new("Torch twin", obj.data)  # a linked duplicate shares the light data
    scene.collection.objects.link(twin)
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    paths = []
    for o in (obj, twin):
        frames, want = _expected_offsets(ldrm, o, scene)
        assert len(_curves(o, "delta_location")) == 3, o.name
        got = _delta_over_frames(o, scene, frames)
        assert float(np.abs(got - want).max()) <= JITTER_TOL, o.name
        paths.append(got)
    assert np.abs(paths[0] - paths[1]).max() > 1e-3, "both users of the light wander the same path"


# ----- attach ----------------------------------------------------------------------------------------------

def test_attach_a_command_line_sequence_plays_file_n_on_frame_n(ldrm, tmp_path):
    from ldrm_addon.bake import bake_ldrm
    from ldrm_addon.cubemap import CubeLayout
    from ldrm_addon.imageio import read_image
    from ldrm_addon.params import LdrmParams

    seq = tmp_path / "cli"
    bake_ldrm(LdrmParams(size=16, speed=6.0), seq, 3, 5)
    scene, light_obj = bh.pano_sphere_scene(res=PANO, samples=4)
    scene.cycles.filter_width = 0.01  # sample each pixel's centre direction (see test_projection)
    scene.frame_start, scene.frame_end = 1, 10
    assert bpy.ops.ldrm.attach(filepath=str(seq / "ldrm_0003.exr")) == {"FINISHED"}
    light = light_obj.data
    assert light.ldrm.image.source == "SEQUENCE"
    iu = _tex(light).image_user
    assert (iu.frame_start, iu.frame_duration, iu.frame_offset) == (3, 3, 2)

    value = _pano_value(tmp_path, light_obj, "f4", frame=4)
    d = bh.equirect_directions(*PANO)
    lay = CubeLayout(16, 1)
    errs = {}
    for f in (3, 4, 5):
        want = lay.sample(read_image(seq / f"ldrm_{f:04d}.exr")[..., :3], d)
        errs[f] = float(np.mean(np.abs(value - want).max(axis=-1) / bh.luminance(want)))
    print(f"frame 4 render vs atlas of frame 3/4/5: {errs}")
    assert errs[4] <= SEQ_FRAME_ERR_MAX, errs
    assert min(errs[3], errs[5]) >= SEQ_OTHER_FACTOR * errs[4], errs


def test_attach_numbered_files_without_manifest_as_a_sequence(ldrm, tmp_path):
    from ldrm_addon.bake import bake_ldrm
    from ldrm_addon.params import LdrmParams

    bake_ldrm(LdrmParams(size=8), tmp_path / "cli", 3, 5)
    loose = tmp_path / "loose"
    loose.mkdir()
    for f in (3, 4, 5):
        shutil.copy(tmp_path / "cli" / f"ldrm_{f:04d}.exr", loose / f"fire_{f:03d}.exr")
    _light_scene(tmp_path, save=False)
    light = bpy.context.active_object.data
    assert bpy.ops.ldrm.attach(filepath=str(loose / "fire_004.exr")) == {"FINISHED"}
    assert light.ldrm.image.source == "SEQUENCE"
    assert os.path.basename(light.ldrm.image.filepath) == "fire_003.exr"
    iu = _tex(light).image_user
    assert (iu.frame_start, iu.frame_duration, iu.frame_offset) == (3, 3, 2)
    assert _proj_group(light).nodes["Atlas UV"].inputs["Face Size"].default_value == 8


@pytest.mark.parametrize("border", [1, 2])
def test_attach_a_single_image_infers_its_layout(ldrm, tmp_path, border):
    from ldrm_addon.cubemap import CubeLayout
    from ldrm_addon.imageio import write_image

    layout = CubeLayout(16, border)
    path = tmp_path / "atlas.exr"  # no frame number, no manifest
    write_image(path, bh.coded_atlas(layout))
    _light_scene(tmp_path, save=False)
    light = bpy.context.active_object.data
    assert bpy.ops.ldrm.attach(filepath=str(path), border=border) == {"FINISHED"}
    assert light.ldrm.image.source == "FILE"
    uv = _proj_group(light).nodes["Atlas UV"]
    assert (uv.inputs["Face Size"].default_value, uv.inputs["Border"].default_value) == (16, border)
    assert ldrm.node_groups.light_tree.is_projecting(light) and light.ldrm.enabled


# ----- switching LDRM off -----------------------------------------------------------------------------------

def test_unticking_ldrm_makes_the_light_plain_again(ldrm, tmp_path):
    # The panel's header checkbox is light.ldrm.enabled ("Make this point light a Local Dynamic Radiance
    # Map"). Unticking it must give the plain point light back in the render.
    scene, obj = _light_scene(tmp_path, frames=(1, 1))
    bh.cycles(scene, res=PANO, samples=1)
    bh.add_uv_sphere("Sphere", 3.0, bh.diffuse_material(), segments=24, rings=12)
    bh.add_camera((0, 0, 0), bh.PANO_ROTATION, pano=True)
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    obj.data.ldrm.enabled = False
    unticked = bh.render(tmp_path / "unticked.exr", 1)
    plain = bh.render_plain(tmp_path / "plain.exr", obj, 1)
    diff = bh.rel_diff(unticked, plain)
    assert diff < 1e-4, f"with LDRM unticked the light still renders its map ({diff:.2%} from a plain light)"


def test_a_sequence_from_frame_0_plays_and_holds_its_ends(ldrm, tmp_path):
    # Scenes often start at frame 0; and past either end of the bake the light holds the nearest baked frame
    # instead of wrapping around (so a longer scene does not jump back).
    from ldrm_addon.cubemap import CubeLayout
    from ldrm_addon.imageio import read_image

    scene, obj = bh.pano_sphere_scene(res=PANO, samples=1)
    scene.cycles.filter_width = 0.01
    scene.frame_start, scene.frame_end = 0, 2
    obj.data.ldrm.size, obj.data.ldrm.speed = 8, 6.0
    bh.save_blend(tmp_path / "scene.blend")
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    folder = tmp_path / "ldrm" / obj.data.name
    d = bh.equirect_directions(*PANO)
    atlases = {f: CubeLayout(8, 1).sample(read_image(folder / f"ldrm_{f:04d}.exr")[..., :3], d) for f in (0, 1, 2)}
    for frame, shows in ((0, 0), (1, 1), (2, 2), (5, 2)):
        value = _pano_value(tmp_path, obj, f"f{frame}", frame=frame)
        errs = {f: float(np.mean(np.abs(value - a).max(axis=-1) / bh.luminance(a))) for f, a in atlases.items()}
        best = min(errs, key=errs.get)
        assert best == shows and errs[shows] <= SEQ_FRAME_ERR_MAX, f"scene frame {frame}: {errs}"


def test_a_bake_folder_with_foreign_files_is_refused(ldrm, tmp_path):
    scene, obj = _light_scene(tmp_path)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    obj.data.ldrm.directory = str(mine)
    with pytest.raises(RuntimeError, match="not part of a bake"):
        bpy.ops.ldrm.bake()
    assert os.listdir(mine) == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep me"
    assert sorted(os.listdir(tmp_path)) == ["mine", "scene.blend"]


def test_lights_whose_names_clean_alike_get_their_own_bakes(ldrm, tmp_path):
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    objs = [bh.add_point_light(name) for name in ("Torch 1", "Torch_1")]
    for seed, o in enumerate(objs):
        o.data.ldrm.enabled, o.data.ldrm.size, o.data.ldrm.seed = True, 8, seed
    bh.save_blend(tmp_path / "scene.blend")
    assert bpy.ops.ldrm.bake(all_lights=True) == {"FINISHED"}
    paths = [os.path.normpath(bpy.path.abspath(o.data.ldrm.image.filepath)) for o in objs]
    assert paths[0] != paths[1], f"both lights show {paths[0]}"


def test_strength_scales_the_light_without_a_rebake(ldrm, tmp_path):
    scene, obj = bh.pano_sphere_scene(res=PANO, samples=1)
    scene.frame_start = scene.frame_end = 1
    obj.data.ldrm.size = 8
    bh.save_blend(tmp_path / "scene.blend")
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    one = bh.render(tmp_path / "one.exr", 1)
    obj.data.ldrm.strength = 2.0
    two = bh.render(tmp_path / "two.exr", 1)
    ratio = float(bh.luminance(two).mean() / bh.luminance(one).mean())
    assert ratio == pytest.approx(2.0, rel=1e-3), f"strength 1 -> 2 changed the brightness by {ratio:.4f}x"


def test_a_duplicated_light_and_its_original_each_keep_their_own_group_and_image(ldrm, tmp_path):
    # Shift+D copies a light's data, and with it the copy's pointers to the original's group and image. Baking
    # either of the two afterwards, in any order, must leave each light on a group and image named after it.
    scene, obj = _light_scene(tmp_path, frames=(1, 1), size=8)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    copy = obj.copy()
    copy.data = obj.data.copy()
    copy.name = copy.data.name = "Torch copy"
    scene.collection.objects.link(copy)
    for order in (("Torch",), ("Torch", "Torch copy"), ("Torch copy", "Torch")):
        for name in order:
            bh.select_only(bpy.data.objects[name])
            assert bpy.ops.ldrm.bake() == {"FINISHED"}
        names = {o.name: (o.data.ldrm.projection.name, o.data.ldrm.image.name) for o in (obj, copy)}
        assert names["Torch"] == ("LDRM Cubemap Projection (Torch)", "LDRM Torch"), (order, names)
        if "Torch copy" in order:
            assert names["Torch copy"] == ("LDRM Cubemap Projection (Torch copy)", "LDRM Torch copy"), (order, names)
        assert obj.data.ldrm.image != copy.data.ldrm.image or "Torch copy" not in order
        assert sum(g.name.startswith("LDRM Cubemap Projection") for g in bpy.data.node_groups) <= 2, \
            [g.name for g in bpy.data.node_groups]


def test_typed_floats_reach_the_engine_as_typed(ldrm):
    # Blender stores float properties as float32 (0.1 -> 0.10000000149); the engine must get the 0.1 the
    # artist typed, as the command line would, so the same settings give the same bytes in both.
    obj = bh.add_point_light("Typed")
    obj.data.ldrm.flicker, obj.data.ldrm.frequency = 0.1, 2.3
    obj.data.ldrm_flame.turbulence = 3.3
    p = ldrm.operators.properties.ldrm_params(obj.data, bpy.context.scene)
    assert (p.flicker, p.frequency) == (0.1, 2.3)
    assert ldrm.operators.flame_properties.flame_params(obj.data).turbulence == 3.3
