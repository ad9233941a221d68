"""The EEVEE spot-cluster method: an LDRM light shown in EEVEE as spots fitted to its map (operators/eevee.py).
The default shadow-shell method has its own tests (test_eevee_shell.py).

Render tests are few and tiny (EEVEE costs seconds a render here, plus a one-off shader compile): one room for
the fidelity against Cycles, one split room for shadows and an untouched second light. Everything else is
asserted on Blender data, or with Cycles renders.
"""

import math

import mathutils

import bpy
import numpy as np
import pytest

import blender_helpers as bh

# Keyframes are float32: relative rounding 6e-8 of energies of order 1-100.
KEY_TOL = 1e-5
# The goal: the EEVEE wall pattern (normalised) correlates >= 0.8 with the Cycles render at the default frequency.
MIN_WALL_CORRELATION = 0.8
# The fit keeps the map's mean to 0.1 % (engine test); EEVEE's and Cycles' plain point lights agree to 0.2 % on
# this room (measured 0.6211 / 0.6221); what is left is pattern detail the cluster cannot resolve.
MEAN_RATIO_TOL = 0.03
# Samples of the plain-light EEVEE reference in the wall-pattern tests (hard shadows: nothing to average but
# anti-aliasing; measured: shell correlation 0.890 against 0.894 with a 32-sample reference, mean the same; in
# the supersampled shell test 0.900 with a 1- or a 4-sample reference, mean EEVEE/Cycles 0.9989 / 0.9973).
PLAIN_REFERENCE_SAMPLES = 1
# A white light must stay white: chromaticity of its pixels, max |channel / mean - 1| (EEVEE's render of a
# white light is neutral to float rounding; 1e-3 leaves room for the 16-bit-free float EXR round trip).
WHITE_TOL = 1e-3
# Behind the wall the LDRM light must leave nothing: its share there, relative to its mean on its own side
# (shadow-map leaks at the wall foot are a few pixels; measured < 1e-3).
LEAK_MAX = 0.01
FACTORS = ("diffuse_factor", "specular_factor", "transmission_factor", "volume_factor")


def eevee_settings(scene, res=(48, 48), samples=1):
    scene.render.engine = bh.eevee_engine()
    scene.eevee.taa_render_samples = samples
    # one shadow ray, not the 4 a halftone's set-up gives the scene (ldrm_addon.shell.HALFTONE_SHADOW_RAYS):
    # the grain is worst there, so each measured property holds at 4 too; 4 rays cost these renders 22 %
    scene.eevee.shadow_ray_count = 1
    scene.render.resolution_x, scene.render.resolution_y = res


def rna_state(struct, depth=0, seen=None):
    """Every RNA property of ``struct`` as plain values (ID pointers by name; nested structs recursed), so two
    states can be compared exactly."""
    out = {}
    for p in struct.bl_rna.properties:
        k = p.identifier
        if k in ("rna_type", "session_uid", "is_evaluated", "original", "users", "tag", "preview"):
            continue
        try:
            v = getattr(struct, k)
        except AttributeError:
            continue
        if p.type == "POINTER":
            if v is None:
                out[k] = None
            elif isinstance(v, bpy.types.ID):
                out[k] = ("ID", v.name)
            elif depth < 3:
                out[k] = rna_state(v, depth + 1)
        elif p.type == "COLLECTION":
            out[k] = [rna_state(i, depth + 1) if depth < 2 else None for i in v]
        elif getattr(p, "is_array", False) or (p.type in ("FLOAT", "INT", "BOOLEAN") and p.array_length > 0):
            out[k] = tuple(v) if not hasattr(v, "__len__") or not len(v) or not hasattr(v[0], "__len__") \
                else tuple(tuple(r) for r in v)
        else:
            out[k] = v
    return out


def _baked_light(tmp_path, frames=(1, 3), size=16, location=(0.0, 0.0, 1.5), name="Torch", **ldrm):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frames
    obj = bh.add_point_light(name=name, energy=300.0, location=location)
    obj.data.ldrm.size = size
    for k, v in ldrm.items():
        setattr(obj.data.ldrm, k, v)
    obj.data.ldrm.directory = str(tmp_path / f"bake_{name}")
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    return scene, obj


def tinted_light(tmp_path):
    """A light baked over 4 frames with a colour and a strength of its own: its helpers must key both."""
    scene, obj = _baked_light(tmp_path, frames=(1, 4), speed=6.0)
    obj.data.color = (1.0, 0.8, 0.6)
    obj.data.ldrm.strength = 2.0
    return scene, obj, obj.data


def scene_state(obj, other, scene) -> dict:
    """What set-up and removal of EEVEE helpers must give back exactly: the light's and its object's RNA, the
    other light's, the data-block counts and the scene's collections."""
    return {"light": rna_state(obj.data), "object": rna_state(obj), "other": rna_state(other.data),
            "counts": _counts() | {"meshes": len(bpy.data.meshes)}, "children": len(scene.collection.children)}


def _counts():
    return {k: len(getattr(bpy.data, k)) for k in ("objects", "lights", "actions", "collections", "node_groups",
                                                    "materials", "images")}


# ----- Blender data --------------------------------------------------------------------------------------------

def test_cluster_is_made_and_removed_exactly(ldrm, tmp_path):
    scene, obj = _baked_light(tmp_path)
    other = bh.add_point_light(name="White", energy=50.0, location=(1.0, 0.0, 1.0))
    obj.data.diffuse_factor = 0.7  # a user's own EEVEE influence must come back, and carry over to the spots
    obj.data.ldrm.eevee_spots = 24
    obj.data.ldrm.eevee_method = "SPOTS"
    before = scene_state(obj, other, scene)
    bh.select_only(obj)
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}

    spots = [o for o in obj.children if o.type == "LIGHT"]
    assert len(spots) == 24 and all(o.data.type == "SPOT" for o in spots)
    assert all(getattr(obj.data, f) == 0.0 for f in FACTORS)
    assert all(o.data.diffuse_factor == pytest.approx(0.7) for o in spots)
    # grouped in the outliner: one "LDRM Helpers" collection in the scene, the light's spots in a child of it
    helpers = ldrm.operators.common.helpers_collection(scene)
    assert obj.data.ldrm.eevee_collection.name in helpers.children
    assert obj.data.ldrm.eevee_collection.name not in scene.collection.children
    assert all(o.name in obj.data.ldrm.eevee_collection.objects for o in spots)
    # hidden from Cycles by a zero-strength light tree, which EEVEE ignores
    for o in spots:
        emit = next(n for n in o.data.node_tree.nodes if n.bl_idname == "ShaderNodeEmission")
        assert ldrm.compat.light_tree_surface(o.data) == emit and emit.inputs["Strength"].default_value == 0.0
    assert rna_state(other.data) == before["other"]  # other lights are untouched

    assert bpy.ops.ldrm.eevee_disable() == {"FINISHED"}
    assert scene_state(obj, other, scene) == before


def test_spot_keys_follow_the_baked_frames_and_the_lamp(ldrm, tmp_path):
    from ldrm_addon.cluster import ClusterFit, SpotCluster, energy_and_colour
    from ldrm_addon.cubemap import CubeLayout
    from ldrm_addon.imageio import read_image

    scene, obj, light = tinted_light(tmp_path)
    light.ldrm.eevee_spots = 16
    light.ldrm.eevee_method = "SPOTS"
    ldrm.operators.eevee.enable(obj, scene)
    spots = sorted((o for o in obj.children), key=lambda o: o["ldrm_eevee_spot"])
    fit = ClusterFit(SpotCluster(16), CubeLayout(16, 1))
    folder = tmp_path / "bake_Torch"
    seen = []
    for f in range(1, 5):
        w = fit.solve(read_image(folder / f"ldrm_{f:04d}.exr"))
        e, c = energy_and_colour(w * np.array(light.color) * light.energy * 2.0)
        scene.frame_set(f)
        got_e = np.array([o.data.energy for o in spots])
        got_c = np.array([o.data.color[:] for o in spots])
        np.testing.assert_allclose(got_e, e, rtol=KEY_TOL)
        np.testing.assert_allclose(got_c, c, atol=KEY_TOL)
        seen.append(got_e)
    assert np.abs(seen[0] - seen[3]).max() > 0.05 * seen[0].max()  # it flickers
    assert not ldrm.operators.eevee.is_stale(light)
    light.energy = 100.0
    assert ldrm.operators.eevee.is_stale(light)


def test_spots_turn_and_dance_with_the_light(ldrm, tmp_path):
    import mathutils

    scene, obj = _baked_light(tmp_path, frames=(1, 2), jitter_amplitude=0.1)
    obj.data.ldrm.eevee_spots = 8
    obj.data.ldrm.eevee_method = "SPOTS"
    obj.rotation_euler = (0.3, -0.5, 1.1)
    ldrm.operators.eevee.enable(obj, scene)
    from ldrm_addon.cluster import SpotCluster

    cluster = SpotCluster(8)
    for f in (1, 2):
        scene.frame_set(f)
        bpy.context.view_layer.update()
        R = obj.matrix_world.to_3x3().normalized()
        for o in obj.children:
            assert (o.matrix_world.translation - obj.matrix_world.translation).length < 1e-6
            axis = -(o.matrix_world.to_3x3().normalized().col[2])
            want = R @ mathutils.Vector(cluster.directions[o["ldrm_eevee_spot"]])
            assert axis.angle(want) < 1e-5
    assert obj.delta_location.length > 0  # the light did move (dancing shadows)


def test_every_user_of_the_light_gets_spots_and_toggling_ldrm_hides_them(ldrm, tmp_path):
    scene, obj = _baked_light(tmp_path, frames=(1, 1))
    twin = obj.copy()
    scene.collection.objects.link(twin)
    obj.data.ldrm.eevee_spots = 8
    obj.data.ldrm.eevee_method = "SPOTS"
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    assert len(obj.children) == 8 and len(twin.children) == 8
    coll = obj.data.ldrm.eevee_collection
    obj.data.ldrm.enabled = False  # the checkbox's own update does it: no second call
    assert coll.hide_render and obj.data.diffuse_factor == 1.0
    obj.data.ldrm.enabled = True
    assert not coll.hide_render and obj.data.diffuse_factor == 0.0


def test_set_up_without_a_map_is_refused_and_changes_nothing(ldrm, tmp_path):
    obj = bh.add_point_light()
    before = rna_state(obj.data)
    with pytest.raises(RuntimeError, match="Bake LDRM"):
        bpy.ops.ldrm.eevee_enable()
    assert rna_state(obj.data) == before and not obj.children


# ----- renders -----------------------------------------------------------------------------------------------

def _room(tmp_path, radius=0.0):
    scene = bpy.context.scene
    bh.cycles(scene, res=(48, 48), samples=4, bounces=0)
    bh.add_box_room()
    scene.frame_start = scene.frame_end = 1
    obj = bh.add_point_light(energy=300.0, location=(0.0, 0.0, 1.5), radius=radius)
    obj.data.ldrm.directory = str(tmp_path / "bake")
    bh.add_camera((0.0, -2.9, 1.5), (math.radians(90), 0.0, 0.0), lens=10.0)
    bh.select_only(obj)
    return scene, obj


def test_cycles_renders_the_same_with_the_cluster(ldrm, tmp_path):
    scene, obj = _room(tmp_path)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    without = bh.render(tmp_path / "without.exr")
    obj.data.ldrm.eevee_spots = 32
    obj.data.ldrm.eevee_method = "SPOTS"
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    with_ = bh.render(tmp_path / "with.exr")
    np.testing.assert_array_equal(with_, without)


def _box_average(px, k):
    """Mean of each k x k block of pixels: a render at k times the size, seen at the base size."""
    h, w = px.shape[:2]
    return px.reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3))


def wall_pattern(tmp_path, method: str, samples: int, size: int = 48, supersample: int = 1,
                 radius: float = 0.0) -> tuple[float, float, float]:
    """Bake the room's light (default parameters: frequency 1.5), set up EEVEE by ``method`` and return the wall
    pattern's correlation EEVEE/Cycles, the mean EEVEE/Cycles and the Cycles pattern's spread, each engine's
    render divided by a plain light's in the same engine, compared at ``size`` x ``size`` pixels. Every render is
    made at ``supersample`` times that size and box-averaged back to it; the light has ``radius``."""
    scene, obj = _room(tmp_path, radius)
    rendered = size * supersample
    scene.render.resolution_x = scene.render.resolution_y = rendered
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    cyc_ldrm = _box_average(bh.render(tmp_path / "c_ldrm.exr"), supersample)
    cyc_plain = _box_average(bh.render_plain(tmp_path / "c_plain.exr", obj), supersample)
    obj.data.ldrm.eevee_method = method
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}  # the default 128 spots for SPOTS
    eevee_settings(scene, res=(rendered, rendered), samples=samples)
    eev_ldrm = _box_average(bh.render(tmp_path / "e_ldrm.exr"), supersample)
    # The plain light has no stochastic transparency to average: PLAIN_REFERENCE_SAMPLES give its picture
    # (measured: correlation 0.004 lower than with a reference at the LDRM's 32 samples) at a fraction of the cost.
    scene.eevee.taa_render_samples = min(samples, PLAIN_REFERENCE_SAMPLES)
    eev_plain = _box_average(bh.render_plain(tmp_path / "e_plain.exr", obj), supersample)

    # EEVEE leaves a few pixels black along the room's edges (shadow-map acne, 0.2 % of pixels): no pattern there
    lit = ((bh.luminance(cyc_plain) > 0.05 * bh.luminance(cyc_plain).max())
           & (bh.luminance(eev_plain) > 0.05 * bh.luminance(eev_plain).max()))
    pattern_c = bh.luminance(cyc_ldrm)[lit] / bh.luminance(cyc_plain)[lit]
    pattern_e = bh.luminance(eev_ldrm)[lit] / bh.luminance(eev_plain)[lit]
    corr = float(np.corrcoef(pattern_c, pattern_e)[0, 1])
    ratio = float(bh.luminance(eev_ldrm).mean() / bh.luminance(cyc_ldrm).mean())
    print(f"{method}: wall pattern correlation EEVEE/Cycles {corr:.3f}; mean EEVEE/Cycles {ratio:.4f}; pattern "
          f"spread {pattern_c.std():.3f}")
    return corr, ratio, float(pattern_c.std())


def test_eevee_wall_pattern_matches_cycles(ldrm, tmp_path):
    corr, ratio, spread = wall_pattern(tmp_path, "SPOTS", samples=1)
    assert spread > 0.1  # there is a pattern to match
    assert corr >= MIN_WALL_CORRELATION
    assert ratio == pytest.approx(1.0, abs=MEAN_RATIO_TOL)


def test_real_shadows_and_a_second_white_light_stays_white(ldrm, tmp_path):
    # Two halves of a floor split by a tall wall: the LDRM light on the left, a white light on the right. Each
    # light's half is shadowed from the other light by the wall, so the right half shows the white light alone.
    scene = bpy.context.scene
    bh.cycles(scene, res=(48, 24), samples=1)
    scene.frame_start = scene.frame_end = 1
    white_mat = bh.diffuse_material("W", (1.0, 1.0, 1.0))
    bh.add_mesh("Floor", [(-3, -1.5, 0), (3, -1.5, 0), (3, 1.5, 0), (-3, 1.5, 0)], [(0, 1, 2, 3)], white_mat)
    bh.add_mesh("Wall", [(0, -1.5, 0), (0, 1.5, 0), (0, 1.5, 3), (0, -1.5, 3)], [(0, 1, 2, 3)], white_mat)
    white = bh.add_point_light("White", energy=200.0, location=(1.5, 0.0, 1.0))
    obj = bh.add_point_light("Torch", energy=200.0, location=(-1.5, 0.0, 1.0))
    obj.data.ldrm.directory = str(tmp_path / "bake")
    cam = bpy.data.cameras.new("Top")
    cam.type, cam.ortho_scale = "ORTHO", 6.0
    co = bpy.data.objects.new("Top", cam)
    co.location = (0.0, 0.0, 5.0)
    scene.collection.objects.link(co)
    scene.camera = co
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    obj.data.ldrm.eevee_spots = 64
    obj.data.ldrm.eevee_method = "SPOTS"
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    before_white = rna_state(white.data)
    eevee_settings(scene, res=(48, 24), samples=1)
    img = bh.render(tmp_path / "split.exr")
    assert rna_state(white.data) == before_white

    x = (np.arange(48) + 0.5) / 48 * 6.0 - 3.0
    left, right = img[:, x < -0.3], img[:, x > 0.3]
    chroma = right / right.mean(axis=-1, keepdims=True)
    print(f"white side max chroma error {np.abs(chroma - 1).max():.2e}; LDRM side mean colour "
          f"{left.reshape(-1, 3).mean(0)}")
    assert np.abs(chroma - 1).max() < WHITE_TOL                    # the white light is neither tinted...
    lum_r = bh.luminance(right)
    white.hide_render = True
    alone = bh.render(tmp_path / "ldrm_alone.exr")                 # ...nor joined by LDRM light through the wall
    leak = bh.luminance(alone[:, x > 0.3]).mean() / bh.luminance(alone[:, x < -0.3]).mean()
    print(f"LDRM light behind the wall: {leak:.2e} of its own side; white side mean {lum_r.mean():.3f}")
    assert leak < LEAK_MAX
    assert left[..., 0].mean() > 1.2 * left[..., 2].mean()        # and the LDRM side is fire-coloured


def test_a_cluster_too_big_for_the_shadow_pool_is_flagged(ldrm, tmp_path):
    # Measured: 2048 shadowed spots overflowed the default 512 MB pool (2236 / 2048 pages, missing shadows).
    scene, obj = _baked_light(tmp_path, frames=(1, 1))
    # a lantern: a small closed box around the light inside a room, so every spot has something to shadow
    bh.add_box_room()
    lantern = bh.add_box_room(half=(0.2, 0.2, 0.2), center=(0.0, 0.0, 1.5))
    lantern.name = "Lantern"
    bh.select_only(obj)
    obj.data.ldrm.eevee_spots = 64
    obj.data.ldrm.eevee_method = "SPOTS"
    info = ldrm.operators.eevee.enable(obj, scene)
    assert info["shadowed"] == 64
    assert ldrm.operators.eevee.shadow_pool_warning(scene) is None
    scene.eevee.shadow_pool_size = "16"  # 64 pages
    assert "Pool Size" in ldrm.operators.eevee.shadow_pool_warning(scene)
    obj.data.ldrm.eevee_collection.hide_render = True  # hidden spots take no pages
    assert ldrm.operators.eevee.shadow_pool_warning(scene) is None


# ----- spots that need no shadow map ----------------------------------------------------------------------------

# Shadowless spots where nothing in the cone is shadowed must not change the picture: EEVEE render of the surveyed
# cluster against the same cluster with every spot shadowed, mean |difference| relative to the mean (EEVEE at
# one sample is deterministic; measured 0 to 4e-4: shadow-map filtering at the lit wall's edges differs).
SURVEY_TOL = 5e-3


def test_only_spots_with_something_to_shadow_get_a_shadow_map(ldrm, tmp_path):
    scene = bpy.context.scene
    bh.cycles(scene, res=(48, 48), samples=1)
    scene.frame_start = scene.frame_end = 1
    bh.add_box_room()
    pillar = bh.add_box_room(half=(0.2, 0.2, 1.0), center=(1.0, 0.0, 1.0))  # a closed box: a pillar
    pillar.name = "Pillar"
    obj = bh.add_point_light(energy=300.0, location=(0.0, 0.0, 1.5))
    obj.data.ldrm.directory = str(tmp_path / "bake")
    obj.data.ldrm.size = 16
    bh.add_camera((-2.9, 0.0, 1.5), (math.radians(90), 0.0, math.radians(-90)), lens=12.0)
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    obj.data.ldrm.eevee_spots = 64
    obj.data.ldrm.eevee_method = "SPOTS"
    info = ldrm.operators.eevee.enable(obj, scene)
    spots = ldrm.operators.eevee_helpers.EeveeHelpers(obj.data).spots()
    shadowed = [o for o in spots if o.data.use_shadow]
    # the pillar spans about 30 x 50 degrees seen from the light: a few spots, not all, not none
    print(f"{len(shadowed)} of {len(spots)} spots shadowed")
    assert info["shadowed"] == len(shadowed) and 0 < len(shadowed) < len(spots) // 2
    toward = mathutils.Vector((1.0, 0.0, 0.0))
    for o in spots:
        axis = -(o.matrix_world.to_3x3().normalized().col[2])
        if axis.angle(toward) < math.radians(5):
            assert o.data.use_shadow, "a spot aimed at the pillar has no shadow"
        if axis.angle(toward) > math.radians(120):
            assert not o.data.use_shadow, "a spot aimed away from the pillar has a shadow"

    eevee_settings(scene, res=(48, 48), samples=1)
    surveyed = bh.render(tmp_path / "surveyed.exr")
    for o in spots:
        o.data[ldrm.operators.eevee_helpers.NEEDS_SHADOW] = True
    ldrm.operators.eevee_helpers.EeveeHelpers(obj.data).copy_settings()
    assert all(o.data.use_shadow for o in spots)
    all_shadowed = bh.render(tmp_path / "all.exr")
    diff = float(np.abs(surveyed - all_shadowed).mean() / all_shadowed.mean())
    print(f"surveyed vs all spots shadowed: {diff:.2e}")
    assert diff < SURVEY_TOL
    # what is parented to the light (a torch's handle) still casts its shadow
    pillar.parent = obj
    pillar.matrix_parent_inverse = obj.matrix_world.inverted()
    assert ldrm.operators.eevee.enable(obj, scene)["shadowed"] == info["shadowed"]
