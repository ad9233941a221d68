"""Flame sprites on a fan of planes at the light (operators/flame.py): the fan, its renders, shadows, coupling.

Sprites are tiny (32 x 64 px, frames 1-4, classic model) and so are the renders. The exact render check looks
at a fan of two planes square-on through an orthographic camera whose pixels are the sprite's texels: plane 0
fills the frame and plane 1 is edge-on (invisible), so every pixel must show its texel, premultiplied and
scaled to the light's radiance (:func:`_radiance_scale`), over a transparent film; with Occlusion 1 the film's
alpha is the sprite's. EEVEE gets one render (its first costs a shader compile of about 20 s here). The flame
in front of a lit wall is ``test_flame_render.py``.
"""

import json
import math

import bpy
import numpy as np
import pytest

import blender_helpers as bh

SPRITE = (32, 64)                # sprite width, height in pixels
FRAMES = (1, 4)
HEIGHT_M = 0.4                   # the fan's world height (default)
# Cycles, pixel = texel, filter 0.01 px: what is left is half-float rounding and the filter's 0.01 px
# (measured max 0.0136 on red peaking at 2.5, 0.0032 on alpha).
CYCLES_EXACT_TOL = 0.02
# EEVEE filters textures and pixels a little even at filter size 0 (edges spread by about a pixel), which moves
# light around but keeps its sum: total emission and coverage of the sprite agree to 0.03 % / 0.02 % (measured).
EEVEE_SUM_TOL = 0.01
HOT_ALPHA_MIN = 0.9              # inside the sprite's opaque core (its alpha 1, eroded by 2 px)
EMPTY_ALPHA_MAX = 0.02           # 3 px or more away from any texel with alpha > 0
KEY_TOL = 1e-6                   # |energy/base - expected|: float32 keys near 100 W give 6e-8
SHADOW_TOL = 1e-3                # fan shown vs hidden, mean |difference| / mean (measured 0: pixel-identical)
SHADOW_CONTROL_MIN = 0.02        # with Cast Shadow on, the floor must darken by at least this (measured 0.047)


def _scene(tmp_path, planes=3, location=(0.0, 0.0, 0.0), **flame):
    flame.setdefault("occlusion", 1.0)  # the film's alpha shows the sprite's coverage
    flame.setdefault("face_camera", False)  # the fan of crossing planes (test_flame_azimuth.py: Face Camera)
    # Listing 1's smooth flame, no edge fade: the exact checks compare texels with pixels, and steep tongues
    # would measure the 0.01 px filter instead of the material
    flame.setdefault("sway", 0.0)
    flame.setdefault("edge_fade", 0.0)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = FRAMES
    obj = bh.add_point_light("Torch", energy=100.0, location=location)
    s = obj.data.ldrm_flame
    s.width, s.height = SPRITE
    s.design_width, s.design_height = SPRITE  # lengths given at the sprite's own size
    s.planes = planes
    s.directory = str(tmp_path / "flame")
    for k, v in flame.items():
        setattr(s, k, v)
    bh.select_only(obj)
    return scene, obj


def _counts():
    return {"objects": len(bpy.data.objects), "meshes": len(bpy.data.meshes), "materials": len(bpy.data.materials),
            "images": len([i for i in bpy.data.images if i.type != "RENDER_RESULT"]),
            "collections": len(bpy.data.collections)}


def _planes(ldrm, obj):
    return ldrm.operators.flame.fan_planes(obj)


def _radiance_scale(obj, folder):
    """What the material multiplies the sprite's emission by, from first principles: the light's power P spread
    so the fan radiates P / (4 pi) per steradian (Blender: a point light of radius r seen directly has radiance
    P / (4 pi x pi r^2)), over the sprite's mean emission x texel area, and over the 2N / pi planes' worth of
    area a fan of N planes shows on average."""
    manifest = json.loads((folder / "manifest.json").read_text())
    light, s = obj.data, obj.data.ldrm_flame
    lum = np.mean([e["luminance"] for e in manifest["files"]])
    texel = (s.world_height / manifest["parameters"]["height"]) ** 2
    return light.energy * 2.0 ** light.exposure / (4 * math.pi * lum * texel * 2 * s.planes / math.pi)


# ----- the fan ---------------------------------------------------------------------------------------------

def test_bake_flame_builds_one_fan_and_rebuilds_it(ldrm, tmp_path):
    scene, obj = _scene(tmp_path, location=(1.0, 2.0, 0.5))
    obj.rotation_euler = (math.radians(30), 0.0, math.radians(20))  # the fan must still stand upright
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    folder = tmp_path / "flame"
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["kind"] == "flame" and manifest["frames"] == {"first": 1, "last": 4, "count": 4}
    assert [e["file"] for e in manifest["files"]] == [f"flame_{f:04d}.exr" for f in range(1, 5)]
    assert all((folder / e["file"]).is_file() and e["flame_power"] > 0 for e in manifest["files"])

    light = obj.data
    s = light.ldrm_flame
    assert s.enabled and (s.baked_first, s.baked_last) == FRAMES
    planes = _planes(ldrm, obj)
    assert [p.name for p in planes] == ["Torch Flame 0", "Torch Flame 1", "Torch Flame 2"]
    coll = bpy.data.collections["LDRM Flames"]
    # grouped in the outliner under the one "LDRM Helpers" collection, with the EEVEE spots
    assert coll.name in ldrm.operators.common.helpers_collection(scene).children
    wz = []
    for k, p in enumerate(planes):
        assert p.parent is obj and p.users_collection == (coll,)
        assert np.allclose(np.array(p.matrix_parent_inverse), np.eye(4))
        assert not p.visible_shadow and not p.visible_diffuse and p.visible_camera
        assert p.data is s.mesh and p.active_material is s.material
        m = np.array(p.matrix_world)
        assert np.allclose(m[:3, 3], (1.0, 2.0, 0.5), atol=1e-6)           # at the light
        assert np.allclose(m[:3, 2], (0.0, 0.0, 1.0), atol=1e-6)           # upright, unit scale
        wz.append(math.degrees(math.atan2(m[1, 0], m[0, 0])))
    assert np.allclose(np.diff(wz), 60.0, atol=1e-4), wz                   # 180 / N degrees apart

    # The rectangle: sprite aspect, heat source (source_y up the sprite) at the light.
    co = np.array([v.co for v in s.mesh.vertices])
    assert np.allclose(np.ptp(co, axis=0), (HEIGHT_M * SPRITE[0] / SPRITE[1], 0.0, HEIGHT_M), atol=1e-6)
    assert co[:, 2].min() == pytest.approx(-s.source_y * HEIGHT_M, abs=1e-6)
    assert len(s.mesh.uv_layers) == 1
    mat = s.material
    assert mat.name == "LDRM Flame (Torch)" and mat.surface_render_method == "BLENDED"
    assert not mat.use_backface_culling and mat.cycles.emission_sampling == "NONE"
    assert s.image.source == "SEQUENCE" and s.image.alpha_mode == "CHANNEL_PACKED"

    before = _counts()
    # collections: "LDRM Flames" inside the one "LDRM Helpers"
    assert before == {"objects": 4, "meshes": 1, "materials": 1, "images": 1, "collections": 2}
    for n in (5, 2, 2):
        s.planes = n
        assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
        assert len(_planes(ldrm, obj)) == n
        assert _counts() == {**before, "objects": 1 + n}
    s.planes = 4  # a live change of an existing fan
    assert len(_planes(ldrm, obj)) == 4 and _counts() == {**before, "objects": 5}
    s.enabled = False
    assert all(p.hide_render for p in _planes(ldrm, obj))


def test_every_object_of_the_light_gets_its_fan(ldrm, tmp_path):
    scene, obj = _scene(tmp_path, planes=2)
    twin = bpy.data.objects.new("Torch Twin", obj.data)  # a linked duplicate: same light data
    scene.collection.objects.link(twin)
    twin.location = (2.0, 0.0, 0.0)
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    assert len(_planes(ldrm, obj)) == len(_planes(ldrm, twin)) == 2
    assert {p.data for p in _planes(ldrm, obj) + _planes(ldrm, twin)} == {obj.data.ldrm_flame.mesh}
    assert _counts() == {"objects": 6, "meshes": 1, "materials": 1, "images": 1, "collections": 2}


def test_bake_flame_errors(ldrm, tmp_path):
    scene, obj = _scene(tmp_path)
    obj.data.ldrm_flame.directory = ""
    with pytest.raises(RuntimeError, match="save the blend file first"):
        bpy.ops.ldrm.bake_flame()
    obj.data.ldrm_flame.directory = obj.data.ldrm.directory = str(tmp_path / "same")
    with pytest.raises(RuntimeError, match="LDRM folder"):
        bpy.ops.ldrm.bake_flame()
    obj.data.ldrm_flame.directory = str(tmp_path / "flame")
    scene.frame_start = 0  # before the flame's start frame (1) and not a loop
    with pytest.raises(RuntimeError, match="start frame"):
        bpy.ops.ldrm.bake_flame()
    assert not _planes(ldrm, obj) and not bpy.data.materials


# ----- renders ---------------------------------------------------------------------------------------------

def _render_rgba(path, frame):
    return bh.render(path, frame, alpha=True).astype(np.float64)


MARGIN = 8  # px of empty film around the sprite in the front view


def _front_view(scene, light):
    """Cycles, transparent film, black world, an orthographic camera at -Y whose pixels are the sprite's texels,
    with MARGIN px around the sprite."""
    w, h = SPRITE
    bh.cycles(scene, res=(w + 2 * MARGIN, h + 2 * MARGIN), samples=4)
    scene.cycles.filter_width = 0.01
    scene.render.film_transparent = True
    z = [v.co.z for v in light.ldrm_flame.mesh.vertices]
    cam = bh.add_camera((0.0, -3.0, 0.5 * (min(z) + max(z))), (math.pi / 2, 0.0, 0.0))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = (max(z) - min(z)) * (h + 2 * MARGIN) / h


def _canvas(path):
    """A sprite frame as the front view should show it: premultiplied RGBA over empty film."""
    from ldrm_addon.imageio import read_image

    px = read_image(path).astype(np.float64)
    out = np.zeros((px.shape[0] + 2 * MARGIN, px.shape[1] + 2 * MARGIN, 4))
    out[MARGIN:-MARGIN, MARGIN:-MARGIN] = px
    return out


def _dilate(mask, r):
    out = mask.copy()
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            out |= np.roll(mask, (dy, dx), axis=(0, 1))
    return out


def _region_checks(img, ref_alpha, label):
    """Alpha high in the sprite's opaque core (alpha 1, eroded by 2 px), ~0 at least 3 px from any texel with
    alpha > 0, and warm where hot."""
    hot = ~_dilate(ref_alpha < 1.0, 2)
    empty = ~_dilate(ref_alpha > 0.0, 3)
    assert hot.sum() > 50 and empty.sum() > 50
    a_hot, a_empty = img[..., 3][hot].min(), img[..., 3][empty].max()
    r, b = img[..., 0][hot].mean(), img[..., 2][hot].mean()
    print(f"{label}: alpha hot min {a_hot:.3f} (> {HOT_ALPHA_MIN}), empty max {a_empty:.4f} "
          f"(< {EMPTY_ALPHA_MAX}); hot mean R {r:.3f} B {b:.4f}")
    assert a_hot > HOT_ALPHA_MIN and a_empty < EMPTY_ALPHA_MAX
    assert r > 10 * b  # blackbody 1000-2000 K: warm


def test_fan_renders_the_sprite_in_cycles(ldrm, tmp_path):
    scene, obj = _scene(tmp_path, planes=2)
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    _front_view(scene, obj.data)
    k = _radiance_scale(obj, tmp_path / "flame")
    ref = _canvas(tmp_path / "flame" / "flame_0002.exr")
    img = _render_rgba(tmp_path / "cycles.exr", 2)
    img[..., :3] /= k
    err = np.abs(img - ref).max(axis=(0, 1))
    other = np.abs(img - _canvas(tmp_path / "flame" / "flame_0003.exr")).max()
    flipped = np.abs(img - ref[::-1]).max()
    print(f"Cycles vs frame 2 texels: max |diff| RGBA {np.round(err, 4)}; vs frame 3: {other:.3f}, "
          f"upside down: {flipped:.3f}")
    assert err.max() < CYCLES_EXACT_TOL and min(other, flipped) > 10 * CYCLES_EXACT_TOL
    _region_checks(img, ref[..., 3], "Cycles")

    # Strength scales the emission, not the coverage (a live change of the material).
    obj.data.ldrm_flame.strength = 2.0
    img2 = _render_rgba(tmp_path / "cycles2.exr", 2)
    assert np.abs(img2[..., :3] / k - 2.0 * ref[..., :3]).max() < 2 * CYCLES_EXACT_TOL
    assert np.abs(img2[..., 3] - ref[..., 3]).max() < CYCLES_EXACT_TOL
    # Three planes: the two new ones at +-60 degrees overlap plane 0; the surroundings stay transparent.
    # Occlusion 0 (the default): the flame only adds light; the film stays transparent, the emission is the same.
    obj.data.ldrm_flame.strength = 1.0
    obj.data.ldrm_flame.occlusion = 0.0
    add = _render_rgba(tmp_path / "additive.exr", 2)
    print(f"occlusion 0: film alpha max {add[..., 3].max():.4f}, max |RGB/k - sprite| "
          f"{np.abs(add[..., :3] / k - ref[..., :3]).max():.4f}")
    assert add[..., 3].max() < CYCLES_EXACT_TOL
    assert np.abs(add[..., :3] / k - ref[..., :3]).max() < CYCLES_EXACT_TOL
    obj.data.ldrm_flame.occlusion = 1.0
    obj.data.ldrm_flame.planes = 3
    img3 = _render_rgba(tmp_path / "cycles3.exr", 2)
    img3[..., :3] /= _radiance_scale(obj, tmp_path / "flame")
    _region_checks(img3, ref[..., 3], "Cycles, 3 planes")


TINT = (0.25, 1.0, 0.45)  # the Magic Flame preset's light colour


def test_the_sprite_takes_the_lights_colour_live_and_with_auto_run_off(ldrm, tmp_path):
    scene, obj = _scene(tmp_path, planes=2)
    obj.data.color = TINT
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    _front_view(scene, obj.data)
    ref = _canvas(tmp_path / "flame" / "flame_0002.exr")
    ref[..., :3] *= _radiance_scale(obj, tmp_path / "flame")
    want = ref[..., :3] * np.array(TINT)
    peak = ref[..., :3].max()

    def err(img, rgb):  # relative to the brightest texel
        return max(np.abs(img[..., :3] - rgb).max() / peak, np.abs(img[..., 3] - ref[..., 3]).max())

    tinted = err(_render_rgba(tmp_path / "tint.exr", 2), want)
    obj.data.color = (1.0, 1.0, 1.0)                       # a live change, no re-bake
    white = err(_render_rgba(tmp_path / "white.exr", 2), ref[..., :3])
    obj.data.color = TINT
    obj.data.ldrm_flame.tint_with_light = False
    untinted = err(_render_rgba(tmp_path / "off.exr", 2), ref[..., :3])
    obj.data.ldrm_flame.tint_with_light = True
    # The material reads the colour itself (an Object attribute of the plane's parent, no driver at all): it
    # must work in a file opened with auto-run off.
    tree = obj.data.ldrm_flame.material.node_tree
    assert tree.animation_data is None or not tree.animation_data.drivers
    path = tmp_path / "tint.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path), use_scripts=False)
    reopened = err(_render_rgba(tmp_path / "reopened.exr", 2), want)
    print(f"max |render - sprite x light colour| / peak: tinted {tinted:.4f}, white light {white:.4f}, tint off "
          f"{untinted:.4f}, reopened with auto-run off {reopened:.4f}")
    assert max(tinted, white, untinted, reopened) < CYCLES_EXACT_TOL
    assert err(_render_rgba(tmp_path / "check.exr", 2), ref[..., :3]) > 10 * CYCLES_EXACT_TOL  # it is tinted


def test_png_sprites_are_premultiplied_in_the_material(ldrm, tmp_path):
    from ldrm_addon.flame import FlameSequence, flame_rgba

    scene, obj = _scene(tmp_path, planes=2, file_format="png16")
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    assert (tmp_path / "flame" / "flame_0002.png").is_file()
    _front_view(scene, obj.data)
    img = _render_rgba(tmp_path / "png.exr", 2)
    params = ldrm.operators.flame_properties.flame_params(obj.data)
    _, emission = flame_rgba(FlameSequence(params).heat(2), params)
    rgba = flame_rgba(FlameSequence(params).heat(2), params, file_format="exr")[0].astype(np.float64)
    a = rgba[..., 3:]
    want = np.where(a > 0, np.minimum(emission / np.where(a > 0, a, 1.0), 1.0) * a, 0.0)  # PNG clips colour at 1
    img = img[MARGIN:-MARGIN, MARGIN:-MARGIN]
    # the PNG sprite is calibrated by the bake's (unclipped) emission, like the EXR
    img[..., :3] /= _radiance_scale(obj, tmp_path / "flame")
    err = np.abs(img[..., :3] - want).max()
    print(f"PNG16 sprite: max |render - min(colour, 1) x alpha| {err:.4f}, alpha {np.abs(img[..., 3:] - a).max():.4f}")
    assert err < CYCLES_EXACT_TOL and np.abs(img[..., 3:] - a).max() < CYCLES_EXACT_TOL


def test_fan_renders_in_eevee(ldrm, tmp_path):
    scene, obj = _scene(tmp_path, planes=2)
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    _front_view(scene, obj.data)
    scene.render.engine = bh.eevee_engine()
    scene.eevee.taa_render_samples = 1
    scene.render.filter_size = 0.0
    ref = _canvas(tmp_path / "flame" / "flame_0002.exr")
    img = _render_rgba(tmp_path / "eevee.exr", 2)
    img[..., :3] /= _radiance_scale(obj, tmp_path / "flame")
    sums = img.sum(axis=(0, 1)) / ref.sum(axis=(0, 1))
    print(f"EEVEE / sprite: sum of R {sums[0]:.4f}, G {sums[1]:.4f}, alpha {sums[3]:.4f}; max |diff| "
          f"{np.abs(img - ref).max():.3f}, mean {np.abs(img - ref).mean():.4f}")
    assert abs(sums[0] - 1) < EEVEE_SUM_TOL and abs(sums[1] - 1) < EEVEE_SUM_TOL
    assert abs(sums[3] - 1) < EEVEE_SUM_TOL
    _region_checks(img, ref[..., 3], "EEVEE")


def test_fan_casts_no_shadow(ldrm, tmp_path):
    # The flame hangs between the light and the floor (offset -0.6 m), where it would shadow if it could.
    scene, obj = _scene(tmp_path, location=(0.0, 0.0, 0.0), offset=-0.6)
    obj.data.shadow_soft_size = 0.1
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    bh.cycles(scene, res=(48, 48), samples=16)
    bh.add_mesh("Floor", [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1)], [(0, 1, 2, 3)], bh.diffuse_material())
    cam = bh.add_camera((0.0, 0.0, 3.0), (0.0, 0.0, 0.0))
    cam.data.type, cam.data.ortho_scale = "ORTHO", 2.0
    planes = _planes(ldrm, obj)
    assert planes and not any(p.visible_shadow for p in planes)
    shown = bh.render(tmp_path / "shown.exr", 2)
    for p in planes:
        p.hide_render = True
    hidden = bh.render(tmp_path / "hidden.exr", 2)
    for p in planes:
        p.hide_render = False
    obj.data.ldrm_flame.cast_shadow = True
    obj.data.ldrm_flame.occlusion = 0.0
    clean = bh.render(tmp_path / "clean.exr", 2)   # a clean flame hides nothing, so it casts no shadow either
    obj.data.ldrm_flame.occlusion = 1.0
    casting = bh.render(tmp_path / "casting.exr", 2)
    diff = bh.rel_diff(shown, hidden)
    y_hid, y_cast = bh.luminance(hidden), bh.luminance(casting)
    dark = float((y_hid - y_cast).sum() / y_hid.sum())
    print(f"floor, fan shown vs hidden: {diff:.2e} (< {SHADOW_TOL}); with Cast Shadow it darkens by {dark:.3f}")
    assert diff < SHADOW_TOL and bh.rel_diff(clean, hidden) < SHADOW_TOL
    assert dark > SHADOW_CONTROL_MIN  # the test can see a shadow when there is one


# ----- coupling --------------------------------------------------------------------------------------------

def _energy_curve(light):
    ad = light.animation_data
    if ad is None or ad.action is None:
        return None
    from bpy_extras import anim_utils

    cb = anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)
    return cb.fcurves.find("energy") if cb is not None else None


def test_coupling_keys_power_from_the_flame(ldrm, tmp_path):
    scene, obj = _scene(tmp_path, couple_intensity=True, coupling_depth=0.5)
    light = obj.data
    s = light.ldrm_flame
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    manifest = json.loads((tmp_path / "flame" / "manifest.json").read_text())
    power = np.array([e["flame_power"] for e in manifest["files"]])
    frames = np.array([e["frame"] for e in manifest["files"]], dtype=float)

    def check(depth):
        fc = _energy_curve(light)
        keys = np.array([k.co for k in fc.keyframe_points])
        assert np.array_equal(keys[:, 0], frames)
        assert all(k.interpolation == "LINEAR" for k in fc.keyframe_points)
        expect = np.clip(1.0 + depth * 0.25 * (power - power.mean()) / power.std(), 0.0, 2.0)
        err = np.abs(keys[:, 1] / 100.0 - expect).max()
        signal = np.abs(keys[:, 1] / 100.0 - 1.0).max()
        print(f"coupling depth {depth}: max key error {err:.1e} of a modulation up to {signal:.1e}")
        assert err < KEY_TOL and (depth == 0 or signal > 10 * KEY_TOL)
        return keys

    assert s.coupled and s.rest_energy == pytest.approx(100.0)
    keys = check(0.5)
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}  # again: replaced, not compounded
    assert np.array_equal(check(0.5), keys) and s.rest_energy == pytest.approx(100.0)
    s.coupling_depth = 1.0  # a live change re-keys
    check(1.0)
    scene.frame_set(3)
    assert light.energy == pytest.approx(100.0 * (1 + 0.25 * (power[2] - power.mean()) / power.std()), rel=1e-6)
    assert len(light.animation_data.drivers) == 0  # keyframes, no drivers

    s.couple_intensity = False
    assert _energy_curve(light) is None and not s.coupled
    assert light.energy == pytest.approx(100.0)
    scene.frame_set(2)
    assert light.energy == pytest.approx(100.0) and not bpy.data.actions


def test_an_old_material_with_tint_drivers_is_upgraded_in_place(ldrm, tmp_path):
    """A version-2 flame material (tint by three 'Averaged Value' drivers) becomes the current one, same data
    block, its drivers gone (the current material reads the light's colour from an attribute)."""
    scene, obj = _scene(tmp_path, planes=2)
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    fd = ldrm.operators.flame_material
    mat = obj.data.ldrm_flame.material
    tree = mat.node_tree
    old = tree.nodes.new("ShaderNodeVectorMath")
    old.name = "Old Light Colour"
    fc = tree.driver_add(old.inputs[1].path_from_id("default_value"), 0)
    fc.driver.type = "AVERAGE"
    mat[fd.VERSION_KEY] = 2
    assert len(tree.animation_data.drivers) == 1
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    assert obj.data.ldrm_flame.material == mat and mat[fd.VERSION_KEY] == fd.MATERIAL_VERSION
    assert not tree.animation_data.drivers and "Old Light Colour" not in tree.nodes
    assert all(n in tree.nodes for n in fd.NODES)
