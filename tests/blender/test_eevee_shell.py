"""The default EEVEE method: a twin point light inside a shadow shell whose transparency is the map
(operators/eevee_shell.py, ldrm_addon/shell.py).

EEVEE renders are tiny (48 x 48); the fidelity test averages EEVEE's stochastic transparent shadows over 4
samples and 4 x 4 pixels of a 128 x 128 render, the others use one sample (deterministic: the same scene renders the same pixels).
"""


import math

import bpy
import numpy as np
import pytest

import blender_helpers as bh
from test_eevee import (FACTORS, _baked_light, _counts, _room, eevee_settings, rna_state, scene_state,
                        tinted_light, wall_pattern)

# Keyframes are float32: relative rounding 6e-8 of energies of order 1-100.
KEY_TOL = 1e-5
# The goal: the EEVEE wall pattern (each engine's render divided by its plain light's) correlates >= 0.85 with
# the Cycles one at the default noise frequency. Measured on this room at 64 x 64: 0.83 / 0.90 / 0.95 at 16 / 32 /
# 64 EEVEE samples (the grain of stochastic transparency falls like 1 / sqrt(samples)). The test renders at
# 128 x 128 with 4 samples and compares 4 x 4 pixel means (32 x 32): 0.900, against 0.890 at 48 x 48 with 32
# samples, in 4.8 s instead of 28.7 s of EEVEE render (Blender 5.2, software GL: EEVEE's cost here goes with the
# samples, hardly with the pixels). Sixteen pixels average less grain than sixteen samples (4 x 4 pixels of 2
# samples: 0.812) because the twin's shadow texels follow the view (2 px), so neighbouring pixels share texels.
MIN_WALL_CORRELATION = 0.85
FIDELITY_SAMPLES = 4
FIDELITY_SIZE, FIDELITY_SUPERSAMPLE = 32, 4
# The shell passes Y / peak exactly and the twin emits power x peak: the mean is the map's (measured 1.000-1.002;
# EEVEE's and Cycles' plain lights agree to 0.2 % here).
MEAN_RATIO_TOL = 0.03
# A soft light (radius 6 cm) gets the halftone shell under filtered soft shadows (ldrm_addon/shell.py,
# HALFTONE_EXPONENT): no stochastic transparency, so few samples; the exponent is a fit of EEVEE's response, so
# the mean is looser.
HALFTONE_SAMPLES = 4
HALFTONE_MEAN_TOL = 0.08


def _managed(obj):
    return {o.get("ldrm_eevee_shell"): o for o in obj.children if "ldrm_eevee_shell" in o}


def _at_cell_centres(tau, uv, layout):
    """``tau`` (the atlas) at each cell's UV centre as the halftone's Linear image lookup reads it: the 2 x 2
    texels around it (the atlas border holds the neighbouring face, so no lookup leaves the image)."""
    x, y = uv[:, 0] * layout.width - 0.5, (1.0 - uv[:, 1]) * layout.height - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    return ((1 - fx) * (1 - fy) * tau[y0, x0] + fx * (1 - fy) * tau[y0, x0 + 1] + (1 - fx) * fy * tau[y0 + 1, x0]
            + fx * fy * tau[y0 + 1, x0 + 1])


def _in_viewport(me):
    """Which of the halftone mesh ``me``'s cells the viewport draws (ldrm_addon.shell.halftone_levels), in the
    order its evaluated mesh keeps them."""
    from ldrm_addon.shell import LEVEL_RENDER

    level = np.empty(len(me.polygons), dtype=np.int32)
    me.attributes["ldrm_level"].data.foreach_get("value", level)
    return level != LEVEL_RENDER


def test_shell_is_the_default_and_is_made_and_removed_exactly(ldrm, tmp_path):
    scene, obj = _baked_light(tmp_path, frames=(1, 3))
    other = bh.add_point_light(name="White", energy=50.0, location=(1.0, 0.0, 1.0))
    obj.data.diffuse_factor = 0.7
    before = scene_state(obj, other, scene)
    bh.select_only(obj)
    assert obj.data.ldrm.eevee_method == "SHELL"
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}

    parts = _managed(obj)
    assert set(parts) == {"twin", "shell"} and len(obj.children) == 2  # two objects a torch, not 130
    twin, shell = parts["twin"], parts["shell"]
    assert twin.data.type == "POINT" and twin.data.diffuse_factor == pytest.approx(0.7)
    assert all(getattr(obj.data, f) == 0.0 for f in FACTORS)
    emit = ldrm.compat.light_tree_surface(twin.data)
    assert emit.bl_idname == "ShaderNodeEmission" and emit.inputs["Strength"].default_value == 0.0
    assert twin.data.use_shadow and twin.data.use_shadow_jitter and twin.data.shadow_jitter_overblur == 0.0
    # seen by shadows only
    assert shell.visible_shadow and not any((shell.visible_camera, shell.visible_diffuse, shell.visible_glossy,
                                             shell.visible_transmission, shell.visible_volume_scatter))
    mat = shell.data.materials[0]
    outs = {n.target: n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"}
    assert outs["CYCLES"].inputs["Surface"].links[0].from_node.bl_idname == "ShaderNodeBsdfTransparent"
    tex = mat.node_tree.nodes["LDRM Map"]
    assert tex.image == obj.data.ldrm.image  # the very image (and frames) the light tree plays
    assert obj.data.ldrm.eevee_collection.name in ldrm.operators.common.helpers_collection(scene).children
    assert rna_state(other.data) == before["other"]
    once = _counts() | {"meshes": len(bpy.data.meshes)}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}  # re-run: replaced, not duplicated
    assert _counts() | {"meshes": len(bpy.data.meshes)} == once and len(obj.children) == 2

    assert bpy.ops.ldrm.eevee_disable() == {"FINISHED"}
    assert scene_state(obj, other, scene) == before


def test_twin_keys_follow_the_baked_frames(ldrm, tmp_path):
    from ldrm_addon.cubemap import CubeLayout
    from ldrm_addon.imageio import read_image
    from ldrm_addon.shell import shell_levels

    scene, obj, light = tinted_light(tmp_path)
    ldrm.operators.eevee.enable(obj, scene)
    twin = _managed(obj)["twin"]
    maps = np.stack([read_image(tmp_path / "bake_Torch" / f"ldrm_{f:04d}.exr")[..., :3] for f in range(1, 5)])
    lv = shell_levels(maps, CubeLayout(16, 1))
    tau = _managed(obj)["shell"].data.materials[0].node_tree.nodes
    assert next(n for n in tau if n.bl_idname == "ShaderNodeMath").inputs[1].default_value == pytest.approx(
        1.0 / lv.peak, rel=KEY_TOL)
    for f in range(1, 5):
        rgb = lv.colour[f - 1] * np.array(light.color) * light.energy * 2.0 * lv.peak
        scene.frame_set(f)
        got = twin.data.energy * np.array(twin.data.color[:])
        np.testing.assert_allclose(got, rgb, rtol=KEY_TOL)
    assert not ldrm.operators.eevee.is_stale(light)


def test_each_twin_ignores_the_other_lights_shells(ldrm, tmp_path):
    scene, a = _baked_light(tmp_path, frames=(1, 1), name="A", location=(-1.0, 0.0, 1.5))
    _, b = _baked_light(tmp_path, frames=(1, 1), name="B", location=(1.0, 0.0, 1.5))
    for o in (a, b):
        ldrm.operators.eevee.enable(o, scene)
    for me, you in ((a, b), (b, a)):
        links = _managed(me)["twin"].light_linking.blocker_collection
        assert list(links.objects) == [_managed(you)["shell"]]
        assert all(i.light_linking.link_state == "EXCLUDE" for i in links.collection_objects)
    ldrm.operators.eevee.disable(b.data)
    assert _managed(a)["twin"].light_linking.blocker_collection is None  # nothing foreign left to ignore
    assert not any(c.get("ldrm_shadow_link") for c in bpy.data.collections)


def test_a_light_without_shadows_gets_spots(ldrm, tmp_path):
    scene, obj = _baked_light(tmp_path, frames=(1, 1))
    obj.data.use_shadow = False  # nothing would print the map: the shell needs the light's shadow
    obj.data.ldrm.eevee_spots = 8
    info = ldrm.operators.eevee.enable(obj, scene)
    assert info["method"] == "spots" and len(ldrm.operators.eevee_helpers.EeveeHelpers(obj.data).spots()) == 8


# ----- renders -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("radius", [0.0, 0.06])  # the transparent shell, the halftone shell
def test_cycles_renders_the_same_with_the_shell(ldrm, tmp_path, radius):
    scene, obj = _room(tmp_path, radius)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    without = bh.render(tmp_path / "without.exr")
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    assert _managed(obj)
    with_ = bh.render(tmp_path / "with.exr")
    np.testing.assert_array_equal(with_, without)


def _twin_data():
    return next(la for la in bpy.data.lights if la.get("ldrm_eevee_shell") == "twin")


def test_eevee_wall_pattern_matches_cycles(ldrm, tmp_path):
    corr, ratio, spread = wall_pattern(tmp_path, "SHELL", samples=FIDELITY_SAMPLES, size=FIDELITY_SIZE,
                                       supersample=FIDELITY_SUPERSAMPLE)
    twin = _twin_data()  # the fidelity holds at the default shadow detail from the view
    assert twin.use_absolute_resolution and twin.shadow_maximum_resolution > 0.001
    assert spread > 0.1  # there is a pattern to match
    assert corr >= MIN_WALL_CORRELATION
    assert ratio == pytest.approx(1.0, abs=MEAN_RATIO_TOL)


def test_soft_light_wall_pattern_matches_cycles_through_the_halftone(ldrm, tmp_path):
    corr, ratio, spread = wall_pattern(tmp_path, "SHELL", samples=HALFTONE_SAMPLES, size=FIDELITY_SIZE,
                                       supersample=FIDELITY_SUPERSAMPLE, radius=0.06)
    assert _twin_data().get("ldrm_shell_kind") == "halftone"
    assert spread > 0.1
    assert corr >= MIN_WALL_CORRELATION
    assert ratio == pytest.approx(1.0, abs=HALFTONE_MEAN_TOL)


def test_a_soft_light_gets_a_halftone_shell_sized_by_each_frames_map(ldrm, tmp_path):
    from ldrm_addon.imageio import read_image
    from ldrm_addon.shell import halftone_exponent, transmission

    from ldrm_addon.shell import HALFTONE_SHADOW_RAYS

    scene, obj = _baked_light(tmp_path, frames=(1, 3))
    obj.data.shadow_soft_size = 0.06
    before = _counts() | {"meshes": len(bpy.data.meshes)}
    bh.select_only(obj)
    scene.eevee.shadow_ray_count = 1
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    parts = _managed(obj)
    twin, shell = parts["twin"], parts["shell"]
    assert twin.data.get("ldrm_shell_kind") == "halftone"
    assert scene.eevee.shadow_ray_count == HALFTONE_SHADOW_RAYS  # the halftone's grain: the scene's rays raised
    scene.eevee.shadow_ray_count = 2  # the artist's own count since: kept by every later set-up
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    assert scene.eevee.shadow_ray_count == 2
    scene.eevee.shadow_ray_count = HALFTONE_SHADOW_RAYS
    twin, shell = _managed(obj)["twin"], _managed(obj)["shell"]  # made again
    assert not twin.data.use_shadow_jitter  # an opaque caster under filtered soft shadows: drawn once a frame
    assert not shell.data.materials[0].use_transparent_shadow
    assert [m.type for m in shell.modifiers] == ["NODES"]
    once = _counts() | {"meshes": len(bpy.data.meshes)}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}  # re-run: replaced, not duplicated
    assert _counts() | {"meshes": len(bpy.data.meshes)} == once

    shell = _managed(obj)["shell"]
    layout, plan = ldrm.operators.eevee.frame_files(obj.data, scene)
    assert [f for f, _ in plan] == [1, 2, 3]
    peak = ldrm.operators.eevee_shell.levels(plan, layout).peak
    me = shell.data
    n = len(me.polygons)
    full = np.empty(n)
    me.polygons.foreach_get("area", full)
    uv = np.empty(3 * n, dtype=np.float32)
    me.attributes["ldrm_uv"].data.foreach_get("vector", uv)
    uv = uv.reshape(n, 3)
    # a 16-texel map: 40 cells a face edge in renders, so that the 6 cm light's penumbra through its 30 cm shell
    # spans 4 (ldrm_addon.shell.HALFTONE_PENUMBRA_CELLS); the viewport's 32 (what this depsgraph evaluates)
    shown = _in_viewport(me)
    assert len(me.polygons) == 6 * 40 * 40 + 6 * 32 * 32 and shown.sum() == 6 * 32 * 32
    full, uv = full[shown], uv[shown]
    got = []
    half = float(_managed(obj)["twin"].data["ldrm_shell_half"])  # EEVEE's response follows the shell's size
    for frame, path in plan:
        scene.frame_set(frame)
        ev = shell.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        area = np.empty(len(ev.polygons))
        ev.polygons.foreach_get("area", area)
        k = halftone_exponent(half, scene.eevee.shadow_step_count)
        want = 1.0 - _at_cell_centres(transmission(read_image(path), peak), uv, layout) ** (1.0 / k)
        # float32 geometry and luminance: 1e-5 of a cell's area
        np.testing.assert_allclose(area / full, want, atol=1e-5)
        got.append(area / full)
    assert np.abs(got[0] - got[2]).max() > 0.01  # each frame its own map
    scene.frame_set(5)  # past the bake: held at its last file, as the light tree holds it
    ev = shell.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    area = np.empty(len(ev.polygons))
    ev.polygons.foreach_get("area", area)
    np.testing.assert_allclose(area / full, got[2], atol=1e-6)
    # a sequence the artist made cyclic in the light tree plays cyclic in the halftone too: frame 4 shows file 1
    obj.data.ldrm.projection.nodes["LDRM Map"].image_user.use_cyclic = True
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    shell = _managed(obj)["shell"]
    scene.frame_set(4)
    ev = shell.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    ev.polygons.foreach_get("area", area)
    np.testing.assert_allclose(area / full, got[0], atol=1e-6)
    # the scene's shadow step count changes EEVEE's response: the next render's check gives the new exponent
    group = shell.modifiers[0].node_group
    scene.eevee.shadow_step_count = 16
    assert ldrm.operators.eevee_shell.refresh_view(obj.data, scene)
    assert group["ldrm_exponent"] == pytest.approx(halftone_exponent(half, 16))
    assert halftone_exponent(half, 16) != pytest.approx(halftone_exponent(half, 6))
    assert bpy.ops.ldrm.eevee_disable() == {"FINISHED"}
    assert _counts() | {"meshes": len(bpy.data.meshes)} == before
    assert scene.eevee.shadow_ray_count == 1  # no halftone left: the scene's own ray count back


def test_the_shell_kind_follows_the_scenes_shadow_step_count(ldrm, tmp_path):
    """At 16 shadow steps (Paper Settings MEDIUM / HIGH) EEVEE passes nearly all of a 10 cm light's halftone
    (ldrm_addon.shell.HALFTONE_MIN_EXPONENT), so the light gets the transparent shell, by the next render."""
    scene, obj = _baked_light(tmp_path, frames=(1, 1))
    obj.data.shadow_soft_size = 0.10
    bh.select_only(obj)
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    watch = ldrm.operators.eevee_watch

    def kind():
        parts = _managed(obj)
        return (parts["twin"].data.get("ldrm_shell_kind"), parts["twin"].data.use_shadow_jitter,
                parts["shell"].data.materials[0].use_transparent_shadow, len(parts["shell"].modifiers))

    assert kind() == ("halftone", False, False, 1)
    assert watch.update_scene(scene) == []  # nothing changed: nothing done
    scene.eevee.shadow_step_count = 16
    assert (obj.data.name, "refit") in watch.update_scene(scene)
    assert kind() == ("transparent", True, True, 0)
    assert not any(g.bl_idname == "GeometryNodeTree" for g in bpy.data.node_groups)  # nothing left behind
    scene.eevee.shadow_step_count = 6
    assert (obj.data.name, "refit") in watch.update_scene(scene)
    assert kind() == ("halftone", False, False, 1)
    # the artist prefers the exact transparent shell (Halftone Shell off), and back
    obj.data.ldrm.eevee_halftone = False
    assert (obj.data.name, "refit") in watch.update_scene(scene)
    assert kind() == ("transparent", True, True, 0)
    obj.data.ldrm.eevee_halftone = True
    assert (obj.data.name, "refit") in watch.update_scene(scene)
    assert kind() == ("halftone", False, False, 1)
    # a file saved before the halftone existed (its twin has neither key) gets the halftone by the next render
    twin = _managed(obj)["twin"].data
    del twin["ldrm_shell_kind"], twin["ldrm_shell_half"]
    assert (obj.data.name, "refit") in watch.update_scene(scene)
    assert kind() == ("halftone", False, False, 1)
    assert watch.update_scene(scene) == []
    # a halftone saved before the near-wall correction (no ldrm_near on its cells) is rebuilt with it
    me = _managed(obj)["shell"].data
    me.attributes.remove(me.attributes["ldrm_near"])
    assert (obj.data.name, "refit") in watch.update_scene(scene)
    assert "ldrm_near" in _managed(obj)["shell"].data.attributes
    assert kind() == ("halftone", False, False, 1)
    assert watch.update_scene(scene) == []
    # ... and one whose correction came from another version of the gain
    me = _managed(obj)["shell"].data
    me["ldrm_near_version"] = 0
    assert (obj.data.name, "refit") in watch.update_scene(scene)
    assert _managed(obj)["shell"].data["ldrm_near_version"] == ldrm.operators.eevee_shell.NEAR_VERSION
    assert watch.update_scene(scene) == []


@pytest.mark.parametrize("radius", [0.0, 0.06])  # the transparent shell, the halftone shell
def test_rebake_with_a_new_seed_shows_the_new_map_in_eevee(ldrm, tmp_path, radius):
    scene, obj = _room(tmp_path, radius)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    eevee_settings(scene, res=(48, 48), samples=1)
    old = bh.render(tmp_path / "old.exr")
    obj.data.ldrm.seed += 17
    assert bpy.ops.ldrm.bake() == {"FINISHED"}  # no second button
    new = bh.render(tmp_path / "new.exr")
    ldrm.operators.eevee.disable(obj.data)    # the reference: EEVEE set up from scratch on the new bake
    ldrm.operators.eevee.enable(obj, scene)
    fresh = bh.render(tmp_path / "fresh.exr")
    print(f"EEVEE after the re-bake vs set up afresh {bh.rel_diff(new, fresh):.2e}; old map vs new "
          f"{bh.rel_diff(old, fresh):.2%}")
    assert bh.rel_diff(old, fresh) > 0.05, "the new seed did not change the picture; nothing was tested"
    assert bh.rel_diff(new, fresh) < 1e-3


def test_the_panel_names_the_method_and_shows_spots_only_for_the_cluster(ldrm, tmp_path):
    from test_flame_autosize import _draw

    scene, obj = _baked_light(tmp_path, frames=(1, 1))
    panel = ldrm.ui.LDRM_PT_eevee
    props, labels = _draw(panel, obj.data, scene)
    assert "eevee_method" in props and "eevee_spots" not in props
    ldrm.operators.eevee.enable(obj, scene)
    assert "Shadow shell in EEVEE" in _draw(panel, obj.data, scene)[1]
    obj.data.ldrm.eevee_method = "SPOTS"
    obj.data.ldrm.eevee_spots = 8
    ldrm.operators.eevee.enable(obj, scene)
    props, labels = _draw(panel, obj.data, scene)
    assert "eevee_spots" in props and "8 spots in EEVEE" in labels


def test_twin_shadow_detail_follows_the_camera_and_resolution(ldrm, tmp_path):
    """The twin's shadow texel may cover TWIN_TEXEL_PIXELS render pixels where the camera sees the light: the
    limit scales with the pixel (twice the resolution, half the limit), the panel says when the view changed,
    no camera means EEVEE's own choice, and a light's own coarser absolute limit wins."""
    shell = ldrm.operators.eevee_shell
    scene, obj = _room(tmp_path)
    scene.render.resolution_x = scene.render.resolution_y = 480  # fine pixels: the limit stays under its cap
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    twin = _twin_data()
    first = twin.shadow_maximum_resolution
    print(f"twin limit at 480 px: {first:.5f}")
    assert twin.use_absolute_resolution and 0.0 < first < ldrm.operators.eevee_view.LIMIT_MAX / 2
    # an independent bound: the limit is TWIN_TEXEL_PIXELS pixels at some lit point the camera sees, so it is
    # at least the pixel's angle times (nearest camera depth / farthest light distance) in this 6 x 6 x 3 room
    pixel, persp = ldrm.operators.eevee_view.camera_pixel(scene)
    assert persp and first >= ldrm.ldrm_addon.shell.TWIN_TEXEL_PIXELS * pixel * 0.1 / 3.0 - 1e-12
    assert not shell.view_changed(obj.data, scene)

    from test_flame_autosize import _draw

    scene.render.resolution_percentage = 200
    assert shell.view_changed(obj.data, scene)
    assert "Camera, resolution or light moved" in _draw(ldrm.ui.LDRM_PT_eevee, obj.data, scene)[1]
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    twin = _twin_data()
    assert twin.shadow_maximum_resolution == pytest.approx(first / 2, rel=1e-6)
    assert not shell.view_changed(obj.data, scene)

    obj.data.use_absolute_resolution, obj.data.shadow_maximum_resolution = True, 0.02
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    assert _twin_data().shadow_maximum_resolution == pytest.approx(0.02)

    obj.data.use_absolute_resolution, obj.data.shadow_maximum_resolution = False, 0.001
    scene.camera = None
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    twin = _twin_data()
    assert not twin.use_absolute_resolution and twin.shadow_maximum_resolution == pytest.approx(0.001)


def test_the_shadow_detail_samples_the_range_only_when_something_travels(ldrm, tmp_path):
    """A still scene (a torch's dancing shadows move it well under STILL_TRAVEL) is measured on the current
    frame, with no frame change (which would evaluate every halftone); a light that travels is measured over
    three frames of the range and gets the finest detail of them."""
    view = ldrm.operators.eevee_view
    scene, obj = _room(tmp_path)
    scene.render.resolution_x = scene.render.resolution_y = 480  # fine pixels: the limit stays under its cap
    scene.frame_start, scene.frame_end = 1, 24
    obj.data.ldrm.jitter_amplitude = 0.01
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert ldrm.compat.find_fcurve(obj, "delta_location", 0) is not None  # the dancing shadows are keys
    changes = []

    def count(*_args):
        changes.append(1)

    bpy.app.handlers.frame_change_pre.append(count)
    try:
        assert view.still(scene)
        still_limit = view.resolution_limit(scene, [obj])
        assert changes == [] and still_limit > 0.0
        obj.keyframe_insert("location", frame=1)
        obj.location.y += 1.5  # away from the camera by the last frame
        obj.keyframe_insert("location", frame=24)
        scene.frame_set(1)
        changes.clear()
        assert not view.still(scene)
        moving_limit = view.resolution_limit(scene, [obj])
        assert len(changes) >= 3 and scene.frame_current == 1
        # farther from what the camera sees nearest by the end: finer detail there
        print(f"shadow detail: still {still_limit:.5f}, the light travelling {moving_limit:.5f}")
        assert moving_limit < 0.8 * still_limit
    finally:
        bpy.app.handlers.frame_change_pre.remove(count)


def test_eevee_follows_what_the_artist_changes_by_the_next_render(ldrm, tmp_path):
    """No Update button (operators/eevee_watch.py): before a render without a window, whatever went stale is
    brought back: the view's shadow detail, the energy (a re-fit), the radius (the shell's size follows it) and a
    copied shadow setting; once current, a render changes nothing."""
    watch, shell = ldrm.operators.eevee_watch, ldrm.operators.eevee_shell
    scene, obj = _room(tmp_path)
    light = obj.data
    scene.render.resolution_x = scene.render.resolution_y = 480  # fine pixels: the limit stays under its cap
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    first = _twin_data().shadow_maximum_resolution
    assert 0.0 < first < ldrm.operators.eevee_view.LIMIT_MAX / 2
    # rendered only in EEVEE by the helpers' own driver (Cycles draws nothing of them but pays for them): the
    # engine change needs no upkeep
    helpers = list(obj.children)
    assert watch.update_scene(scene) == []
    bpy.context.evaluated_depsgraph_get().update()
    assert all(o.hide_render for o in helpers if o.get("ldrm_eevee_shell"))
    scene.render.engine = ldrm.compat.EEVEE
    bpy.context.evaluated_depsgraph_get().update()
    assert all(what == "shadow links" for _, what in watch.update_scene(scene))
    assert not any(o.hide_render for o in helpers if o.get("ldrm_eevee_shell"))
    scene.render.engine = "CYCLES"
    bpy.context.evaluated_depsgraph_get().update()
    assert all(o.hide_render for o in helpers if o.get("ldrm_eevee_shell"))

    scene.render.engine = "BLENDER_WORKBENCH"  # the handler runs before any engine's render; this one is quick
    scene.render.resolution_percentage = 50
    bpy.ops.render.render()
    assert _twin_data().shadow_maximum_resolution == pytest.approx(2 * first, rel=1e-6)
    assert not shell.view_changed(light, scene)

    scene.frame_set(1)
    power = _twin_data().energy
    light.energy *= 2.0
    assert ldrm.operators.eevee.is_stale(light)
    bpy.ops.render.render()
    assert not ldrm.operators.eevee.is_stale(light)
    scene.frame_set(1)
    assert _twin_data().energy == pytest.approx(2 * power, rel=KEY_TOL)

    light.shadow_soft_size = 0.04
    bpy.ops.render.render()
    twin, box = _twin_data(), _managed(obj)["shell"]
    assert twin.shadow_soft_size == pytest.approx(0.04)
    half = max(abs(v.co.x) for v in box.data.vertices)
    assert half == pytest.approx(shell.half_size(light, scene, [obj]), rel=1e-6)

    light.shadow_filter_radius = 2.5
    assert watch.update_scene(scene) == [(light.name, "settings")]
    assert _twin_data().shadow_filter_radius == pytest.approx(2.5)
    assert watch.update_scene(scene) == []
    assert len(_managed(obj)) == 2 and len(light.ldrm.eevee_collection.objects) == 2  # nothing piled up

    import shutil

    shutil.rmtree(tmp_path / "bake")  # the map is gone: the helpers stay as they were, and it says why
    light.energy *= 1.5
    (name, what), = watch.update_scene(scene)
    print(what)
    assert name == light.name and what.startswith("failed: ") and "re-bake" in what
    assert len(_managed(obj)) == 2


def test_the_interface_timer_refreshes_once_the_changes_stop(ldrm, tmp_path):
    """What the interface's depsgraph handler does (``note_change``: the handler itself only adds the check for a
    window, and the bpy module has none) and the timer it schedules (its body called here: without a window loop
    no timer runs): it waits while changes keep coming, then updates every window's scene."""
    import time

    watch, shell = ldrm.operators.eevee_watch, ldrm.operators.eevee_shell
    assert watch._on_depsgraph_update in bpy.app.handlers.depsgraph_update_post
    scene, obj = _room(tmp_path)
    scene.render.resolution_x = scene.render.resolution_y = 480
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert not watch.note_change()  # no light has EEVEE helpers yet: nothing to watch
    assert not bpy.app.timers.is_registered(watch._tick)
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    first = _twin_data().shadow_maximum_resolution
    scene.render.resolution_percentage = 50
    try:
        assert watch.note_change() and watch.note_change()  # a drag: many changes, one timer
        assert bpy.app.timers.is_registered(watch._tick)
    finally:
        if bpy.app.timers.is_registered(watch._tick):
            bpy.app.timers.unregister(watch._tick)
    wait = watch._tick()
    assert wait is not None and 0.0 < wait <= watch.QUIET_S  # still changing: come back later
    assert shell.view_changed(obj.data, scene)
    watch._last_change = time.monotonic() - 2 * watch.QUIET_S
    assert watch._tick() is None  # done, and unregistered
    assert not shell.view_changed(obj.data, scene)
    assert _twin_data().shadow_maximum_resolution == pytest.approx(2 * first, rel=1e-6)


def test_the_interface_upkeep_runs_only_for_what_it_follows(ldrm, tmp_path):
    """The interface's depsgraph handler asks for a pass (``eevee_watch.follows``) after a change the upkeep
    follows, and for none after a selection, a frame change, a moved wall or an edited material: Blender's own
    depsgraph updates of each change, read by a handler as the add-on's reads them."""
    watch = ldrm.operators.eevee_watch
    scene, obj = _room(tmp_path)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    holder = bpy.data.objects.new("Holder", None)
    scene.collection.objects.link(holder)
    obj.parent = holder
    wall = bpy.data.objects["Room"]
    seen = []

    def handler(_scene, depsgraph):
        seen.append(watch.follows(depsgraph))

    def asks(change, reported=True) -> bool:
        watch._last_change = 0.0
        assert watch._tick() is None  # a pass, as the timer runs it: the scene's state is recorded
        bpy.context.view_layer.update()  # what the pass itself changed
        seen.clear()
        change()
        bpy.context.view_layer.update()
        assert bool(seen) == reported, "Blender reported updates other than expected"
        return any(seen)

    bpy.app.handlers.depsgraph_update_post.append(handler)
    try:
        assert not asks(lambda: setattr(wall, "location", (0.0, 0.0, 0.01)))
        assert not asks(lambda: setattr(wall.active_material, "diffuse_color", (0.5, 0.5, 0.5, 1.0)))
        assert not asks(lambda: wall.select_set(True))
        assert not asks(lambda: scene.frame_set(2), reported=False)  # a frame change calls no handler
        assert asks(lambda: setattr(obj, "location", (0.0, 0.1, 0.0)))
        assert asks(lambda: setattr(holder, "location", (0.0, 0.0, 0.1)))  # the torch moves with its parent
        assert asks(lambda: setattr(obj.data, "energy", 250.0))
        assert asks(lambda: setattr(scene.camera.data, "lens", 12.0))
        assert asks(lambda: setattr(scene.render, "resolution_percentage", 50))
        assert asks(lambda: setattr(scene.eevee, "shadow_step_count", 3))
        assert asks(lambda: scene.collection.objects.unlink(holder))
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(handler)


# A fill light behind a torch-sized shell (30 cm half-size) cast its shadow on the floor: 10.8 % of the pixels
# more than 5 % darker at 96 x 96 (looked at: a grainy dark patch); in this test (48 x 48) with the fill light's
# links removed 13.9 % at 2 samples (14.0 % at 4, 6.2 % at 1); with them, 0.0 % (what could be left is grain).
FILL_DARKER = 0.05
FILL_DARKER_PIXELS_MAX = 0.01
FILL_SAMPLES = 2


def test_other_lights_ignore_the_shells_in_eevee_only(ldrm, tmp_path):
    watch = ldrm.operators.eevee_watch
    scene, obj = _room(tmp_path)
    obj.location.y, obj.data.shadow_soft_size = 0.5, 0.06
    fill = bh.add_point_light(energy=400.0, location=(0.0, 2.0, 2.2))
    fill.data.shadow_soft_size = 0.0
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    watch.update_scene(scene)  # Cycles: no links on the other lights (Cycles pays for any)
    assert fill.light_linking.blocker_collection is None
    scene.render.engine = ldrm.compat.EEVEE
    eevee_settings(scene, samples=FILL_SAMPLES)
    assert ("", "shadow links") in watch.update_scene(scene)
    box = _managed(obj)["shell"]
    links = fill.light_linking.blocker_collection
    assert links is not None and list(links.objects) == [box]
    assert all(i.light_linking.link_state == "EXCLUDE" for i in links.collection_objects)
    assert watch.update_scene(scene) == []  # nothing rewritten: the depsgraph handler is not woken again

    bh.hide_from_renders(_managed(obj)["twin"])  # the fill light alone
    with_shell = bh.render(tmp_path / "with.exr").mean(axis=-1)
    bh.hide_from_renders(box)
    without = bh.render(tmp_path / "without.exr").mean(axis=-1)
    darker = float(np.mean(without - with_shell > FILL_DARKER * without))
    print(f"pixels > {FILL_DARKER:.0%} darker with the shell: {darker:.4f}")
    assert darker <= FILL_DARKER_PIXELS_MAX

    own = bpy.data.collections.new("Artist's blockers")
    fill.light_linking.blocker_collection = own  # the artist's own linking is left alone, and it says so
    assert any(n == fill.name and w.startswith("failed: it has its own shadow linking")
               for n, w in watch.update_scene(scene))
    assert fill.light_linking.blocker_collection == own and len(own.objects) == 0


def test_the_view_key_does_not_change_with_the_frame_but_with_the_animation(ldrm, tmp_path):
    """A moving camera (own keys, or a keyed parent) and a keyed lens give the same view key on every frame, so
    nothing refreshes on each frame of an animation render; editing a key, or moving an unanimated channel,
    changes it."""
    view = ldrm.operators.eevee_view
    scene, obj = _room(tmp_path)
    scene.frame_start, scene.frame_end = 1, 3
    cam = scene.camera
    cam.keyframe_insert("location", frame=1)
    cam.location.y += 1.0
    cam.keyframe_insert("location", frame=3)
    cam.data.keyframe_insert("lens", frame=1)
    cam.data.lens = 20.0
    cam.data.keyframe_insert("lens", frame=3)
    rig = bpy.data.objects.new("Rig", None)
    scene.collection.objects.link(rig)
    rig.keyframe_insert("rotation_euler", frame=1)
    rig.rotation_euler.z = 0.5
    rig.keyframe_insert("rotation_euler", frame=3)
    obj.parent = rig  # the light rides an animated parent
    keys = set()
    for f in (1, 2, 3):
        scene.frame_set(f)
        keys.add(view.view_key(scene, [obj]))
    assert len(keys) == 1
    scene.frame_set(1)
    first = keys.pop()
    cam.rotation_euler.x += 0.1  # not keyed: a real change
    assert view.view_key(scene, [obj]) != first
    cam.rotation_euler.x -= 0.1
    assert view.view_key(scene, [obj]) == first
    fc = ldrm.compat.find_fcurve(cam, "location", 1)
    fc.keyframe_points[-1].co.y += 0.5  # the camera's path changed
    assert view.view_key(scene, [obj]) != first

    # A constraint target's own place counts: moving the target moves the light; a keyed target does not
    # change the key from frame to frame; two objects that target each other do not loop.
    goal = bpy.data.objects.new("Goal", None)
    scene.collection.objects.link(goal)
    obj.constraints.new("COPY_LOCATION").target = goal
    before = view.view_key(scene, [obj])
    goal.location.x += 0.5
    bpy.context.view_layer.update()  # as after the depsgraph update that wakes the watcher
    assert view.view_key(scene, [obj]) != before
    goal.keyframe_insert("location", frame=1)
    goal.location.x += 0.5
    goal.keyframe_insert("location", frame=3)
    assert len({(scene.frame_set(f), view.view_key(scene, [obj]))[1] for f in (1, 2, 3)}) == 1
    goal.constraints.new("TRACK_TO").target = obj
    assert view.view_key(scene, [obj]) == view.view_key(scene, [obj])


# A wall-mounted soft light: the shell is clipped to 0.9 / sqrt 3 of the distance to the wall, so the wall is 1.9
# shell sizes away, where EEVEE's soft shadow leaks through the halftone; the cells towards it open less
# (ldrm_addon.shell.reach_gain). Measured at 240 x 180 with 32 samples, the wall's level within 3.3 shell sizes
# of the light over its level at 6.5-12 (each engine's LDRM render divided by its plain light's): Cycles 1.001,
# EEVEE 1.024 with the correction. The test renders 192 x 144 at one EEVEE sample: the levels are means over
# hundreds of pixels, so pixels average the soft shadow's grain as samples do, and an EEVEE sample costs the same
# at any size here (software GL: 1.2 CPU s a sample on 5.2, 3 on 5.3). Measured on 5.2: Cycles 1.001, EEVEE
# 1.032, without the correction 1.254, in 6 instead of 36 CPU s of EEVEE render. Cycles (no grain left in a level
# at 4 samples) the same size.
NEAR_WALL_TOL = 0.15
NEAR_WALL_SAMPLES = 1
NEAR_WALL_RES = (192, 144)
NEAR_WALL_CYCLES_SAMPLES = 4
NEAR_REACH, FAR_REACH = (0.0, 3.3), (6.5, 12.0)


def _near_wall_room(tmp_path, res=NEAR_WALL_RES):
    scene = bpy.context.scene
    bh.cycles(scene, res=res, samples=NEAR_WALL_CYCLES_SAMPLES, bounces=0)
    bh.add_box_room()  # the wall at y = 3
    scene.frame_start = scene.frame_end = 1
    obj = bh.add_point_light(energy=300.0, location=(0.0, 2.7, 1.5), radius=0.06)
    obj.data.ldrm.directory = str(tmp_path / "bake")
    bh.add_camera((0.0, 0.6, 1.5), (math.radians(90), 0.0, 0.0), lens=20.0)
    bh.select_only(obj)
    return scene, obj


def _wall_reach(scene, obj, half):
    """Per render pixel: the reach (cube distance over the shell's, ldrm_addon.shell.cell_reach) of the point of
    the wall y = 3 it sees, and whether it sees that wall."""
    cam = scene.camera
    w, h = scene.render.resolution_x, scene.render.resolution_y
    frame = [cam.matrix_world @ v for v in cam.data.view_frame(scene=scene)]  # top right, bottom right, ...
    tr, br, bl, tl = (np.array(v) for v in frame)
    u = ((np.arange(w) + 0.5) / w)[None, :, None]
    v = ((np.arange(h) + 0.5) / h)[:, None, None]
    on_frame = tl + (tr - tl) * u + (bl - tl) * v
    origin = np.array(cam.matrix_world.translation)
    ray = on_frame - origin
    t = (3.0 - origin[1]) / ray[..., 1]
    p = origin + ray * t[..., None]
    sees = (np.abs(p[..., 0]) < 2.9) & (p[..., 2] > 0.1) & (p[..., 2] < 2.9)
    light = np.array(obj.matrix_world.translation)
    return np.abs(p - light).max(axis=-1) / half, sees


def _near_level(pattern, reach, sees):
    near = sees & (reach >= NEAR_REACH[0]) & (reach < NEAR_REACH[1])
    far = sees & (reach >= FAR_REACH[0]) & (reach < FAR_REACH[1])
    assert near.sum() > 50 and far.sum() > 200
    return float(pattern[near].mean() / pattern[far].mean())


def test_cells_towards_a_near_wall_open_less_and_follow_the_light(ldrm, tmp_path):
    from ldrm_addon.imageio import read_image
    from ldrm_addon.shell import REACH_FLOOR, halftone_exponent, transmission

    scene, obj = _near_wall_room(tmp_path)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    twin, shell = _managed(obj)["twin"], _managed(obj)["shell"]
    assert twin.data["ldrm_shell_kind"] == "halftone"
    half = float(twin.data["ldrm_shell_half"])
    assert half == pytest.approx(0.9 * 0.3 / 3 ** 0.5, rel=0.02)  # clipped by the wall
    me = shell.data
    n = len(me.polygons)
    shown = _in_viewport(me)
    assert 0 < shown.sum() < n  # a 40-texel map: 40 cells a face edge in renders, 32 in the viewport
    centres = np.empty(3 * n, dtype=np.float32)
    me.polygons.foreach_get("center", centres)
    centres = centres.reshape(n, 3) / half
    near = np.empty(n, dtype=np.float32)
    me.attributes["ldrm_near"].data.foreach_get("value", near)
    to_wall = centres[:, 1] > 0.999  # the +y face, towards the wall 30 cm away
    assert near[to_wall & (np.abs(centres[:, 0]) < 0.3) & (np.abs(centres[:, 2]) < 0.3)].min() == pytest.approx(
        1.0 / REACH_FLOOR - 1.0, rel=1e-5)  # the wall's foot: reach 1.9, the correction's floor
    assert near[centres[:, 1] < -0.999].max() == 0.0  # towards the far wall, 5.7 m away: none
    # each cell's evaluated area follows its own exponent: 1 - tau ** ((1 + near) / k)
    layout, plan = ldrm.operators.eevee.frame_files(obj.data, scene)
    peak = ldrm.operators.eevee_shell.levels(plan, layout).peak
    full = np.empty(n)
    me.polygons.foreach_get("area", full)
    uv = np.empty(3 * n, dtype=np.float32)
    me.attributes["ldrm_uv"].data.foreach_get("vector", uv)
    uv = uv.reshape(n, 3)
    tau_c = _at_cell_centres(transmission(read_image(plan[0][1]), peak), uv, layout)
    k = halftone_exponent(half, scene.eevee.shadow_step_count)
    ev = shell.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    area = np.empty(len(ev.polygons))
    ev.polygons.foreach_get("area", area)
    np.testing.assert_allclose(area / full[shown], 1.0 - np.clip(tau_c, 0, 1)[shown] ** ((1.0 + near[shown]) / k),
                               atol=2e-4)
    # the light moves to the room's middle: by the next render's check its cells see no near wall
    obj.location = (0.0, 0.0, 1.5)
    bpy.context.view_layer.update()
    assert ldrm.operators.eevee_shell.refresh_view(obj.data, scene)
    me.attributes["ldrm_near"].data.foreach_get("value", near)
    assert near[to_wall].max() == 0.0
    assert near.max() < 0.1  # the floor and ceiling are 1.5 m away: reach 9.6, this shell's reference reach


def test_a_wall_near_a_soft_light_is_lit_as_in_cycles(ldrm, tmp_path):
    scene, obj = _near_wall_room(tmp_path)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    pattern_c = bh.luminance(bh.render(tmp_path / "c_ldrm.exr")) / bh.luminance(
        bh.render_plain(tmp_path / "c_plain.exr", obj))
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    twin, shell = _managed(obj)["twin"], _managed(obj)["shell"]
    reach, sees = _wall_reach(scene, obj, float(twin.data["ldrm_shell_half"]))
    eevee_settings(scene, res=NEAR_WALL_RES, samples=NEAR_WALL_SAMPLES)
    plain_e = bh.luminance(bh.render_plain(tmp_path / "e_plain.exr", obj))
    pattern_e = bh.luminance(bh.render(tmp_path / "e_ldrm.exr")) / plain_e
    level_c, level_e = _near_level(pattern_c, reach, sees), _near_level(pattern_e, reach, sees)
    # the same cells with every near correction taken out (ldrm_near = 0): EEVEE leaks near the wall
    attr = shell.data.attributes["ldrm_near"]
    attr.data.foreach_set("value", np.zeros(len(attr.data), dtype=np.float32))
    shell.data.update()
    raw = bh.luminance(bh.render(tmp_path / "e_raw.exr"))
    level_raw = _near_level(raw / plain_e, reach, sees)
    print(f"near-wall level: Cycles {level_c:.3f}, EEVEE {level_e:.3f}, EEVEE uncorrected {level_raw:.3f}")
    assert level_e == pytest.approx(level_c, abs=NEAR_WALL_TOL)
    assert level_raw - level_c > NEAR_WALL_TOL  # what the correction is for
    # a render draws the render cells only, never the viewport's coarser ones: a huge near correction closes a
    # set of cells for good (tau ** 1e4 = 0: each cell's square fills it)
    shown = _in_viewport(shell.data)
    for closed, name in ((~shown, "e_render_closed.exr"), (shown, "e_viewport_closed.exr")):
        attr.data.foreach_set("value", np.where(closed, 1e4, 0.0).astype(np.float32))
        shell.data.update()
        lit = bh.luminance(bh.render(tmp_path / name))[sees].mean() / raw[sees].mean()
        print(f"{name}: wall at {lit:.4f} of the open shell's")
        # closed render cells: the light is shut in; closed viewport cells: the render is the open shell's
        assert lit == (pytest.approx(0.0, abs=0.02) if closed is not shown else pytest.approx(1.0, abs=0.01))
