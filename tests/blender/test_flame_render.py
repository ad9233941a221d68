"""The flame as the viewer sees it, in context: a torch from ``bpy.ops.ldrm.add_torch()`` 30 cm in
front of the grey wall it lights, rendered with its fan and with the fan hidden.

A flame is emissive and (nearly) transparent: it can only add light to what is behind it, and it is far brighter
than the wall it lights. Measured on the flame's pixels (those its sprite covers with alpha > FLAME_ALPHA,
found from a coverage render of the fan alone):

* its brightest 10 % have at least BRIGHT_MIN x the luminance of the wall behind them (the same pixels with
  the fan hidden);
* at most DARK_MAX of them are darker than the wall without the fan, by more than the render noise
  (DARK_TOL, relative).

Renders are tiny (48 x 72 px, frame 6). EEVEE gets one pair of renders (its first costs a shader compile).
"""

import math

import bpy
import numpy as np
import pytest

import blender_helpers as bh

RES = (48, 72)
FRAME = 6
WALL_GAP = 0.3        # m between the torch and the wall, as a wall-mounted torch
FLAME_ALPHA = 0.1     # a pixel belongs to the flame where its sprite's coverage exceeds this
BRIGHT_MIN = 2.0      # brightest 10 % of the flame's pixels / the wall behind them, at least
DARK_MAX = 0.02       # fraction of the flame's pixels darker than the wall without the fan, at most
DARK_TOL = 0.03       # "darker" means below (1 - DARK_TOL) x the wall: Cycles noise between two renders
                      # of the wall at 16 samples is below 1 % per pixel here (measured; EEVEE is exact)


def _torch_scene(tmp_path):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 8
    bh.save_blend(tmp_path / "torch.blend")
    grey = bh.diffuse_material("Grey", (0.5, 0.5, 0.5))
    wall = bh.add_mesh("Wall", [(-1, 0, -1), (1, 0, -1), (1, 0, 1.2), (-1, 0, 1.2)], [(0, 1, 2, 3)], grey)
    scene.cursor.location = (0.0, -WALL_GAP, 0.0)
    assert bpy.ops.ldrm.add_torch() == {"FINISHED"}
    torch = bpy.context.view_layer.objects.active
    s = torch.data.ldrm_flame
    z = [v.co.z for v in s.mesh.vertices]
    # Looking at the wall through the flame, the sprite filling most of the picture's height.
    cam = bh.add_camera((0.0, -2.0, 0.5 * (min(z) + max(z))), (math.pi / 2, 0.0, 0.0))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 1.15 * (max(z) - min(z))
    return scene, torch


def _planes(ldrm, torch):
    return ldrm.operators.flame.fan_planes(torch)


def _coverage(ldrm, scene, torch, tmp_path):
    """The sprite's alpha as the camera sees it: the fan alone, opaque as its alpha says, over empty film."""
    s = torch.data.ldrm_flame
    hidden = [o for o in scene.objects if o.type == "MESH" and o not in _planes(ldrm, torch)]
    before = (scene.render.engine, scene.render.film_transparent, s.occlusion)
    for o in hidden:
        o.hide_render = True
    bh.cycles(scene, res=RES, samples=4)
    scene.render.film_transparent = True
    s.occlusion = 1.0
    try:
        scene.frame_set(FRAME)
        scene.render.image_settings.file_format = "OPEN_EXR"
        scene.render.image_settings.color_mode = "RGBA"
        scene.render.filepath = str(tmp_path / "coverage.exr")
        bpy.ops.render.render(write_still=True)
        from ldrm_addon.imageio import read_image

        alpha = read_image(tmp_path / "coverage.exr")[..., 3].astype(np.float64)
    finally:
        for o in hidden:
            o.hide_render = False
        scene.render.engine, scene.render.film_transparent, s.occlusion = before
    return alpha


def _measure(ldrm, scene, torch, tmp_path, label):
    planes = _planes(ldrm, torch)
    shown = bh.luminance(bh.render(tmp_path / f"{label}_shown.exr", FRAME)).astype(np.float64)
    for p in planes:
        p.hide_render = True
    wall = bh.luminance(bh.render(tmp_path / f"{label}_wall.exr", FRAME)).astype(np.float64)
    for p in planes:
        p.hide_render = False
    return shown, wall


def _check(shown, wall, alpha, label):
    flame = alpha > FLAME_ALPHA
    n = int(flame.sum())
    assert n > 100, f"the flame covers only {n} pixels"
    f, w = shown[flame], wall[flame]
    top = np.argsort(f)[-max(1, n // 10):]
    bright = float(f[top].mean() / w[top].mean())
    dark = float((f < (1.0 - DARK_TOL) * w).mean())
    print(f"{label}: {n} flame pixels; brightest 10% / wall behind them {bright:.2f} (>= {BRIGHT_MIN}); "
          f"darker than the wall {100 * dark:.2f}% (<= {100 * DARK_MAX:.0f}%); wall mean {w.mean():.3f}, "
          f"flame median {np.median(f):.3f}")
    assert bright >= BRIGHT_MIN
    assert dark <= DARK_MAX


def test_torch_flame_is_brighter_than_its_wall_and_never_darkens_it_cycles(ldrm, tmp_path):
    scene, torch = _torch_scene(tmp_path)
    alpha = _coverage(ldrm, scene, torch, tmp_path)
    bh.cycles(scene, res=RES, samples=16)
    shown, wall = _measure(ldrm, scene, torch, tmp_path, "cycles")
    _check(shown, wall, alpha, "Cycles")


def test_torch_flame_is_brighter_than_its_wall_and_never_darkens_it_eevee(ldrm, tmp_path):
    scene, torch = _torch_scene(tmp_path)
    alpha = _coverage(ldrm, scene, torch, tmp_path)
    bh.cycles(scene, res=RES, samples=1)
    scene.render.engine = bh.eevee_engine()
    scene.eevee.taa_render_samples = 1  # the sprite is not stochastic (measured: 205x, 0 % darker; 4 samples: 183x)
    shown, wall = _measure(ldrm, scene, torch, tmp_path, "eevee")
    _check(shown, wall, alpha, "EEVEE")


@pytest.mark.parametrize("change", ["power", "colour"])
def test_flame_follows_the_lights_power_and_colour_live(ldrm, tmp_path, change):
    """The flame's radiance is the light's: doubling Power (or one stop of Exposure) doubles it, a colour
    change tints it, no re-bake."""
    scene, torch = _torch_scene(tmp_path)
    bh.cycles(scene, res=RES, samples=4)
    for o in scene.objects:
        if o.type == "MESH" and o not in _planes(ldrm, torch):
            o.hide_render = True   # the flame alone, over black
    light = torch.data
    before = bh.render(tmp_path / "before.exr", FRAME).astype(np.float64)
    if change == "power":
        light.ldrm_flame.couple_intensity = False   # the coupling keys Power; a plain Power change instead
        base = bh.render(tmp_path / "base.exr", FRAME).astype(np.float64)
        light.energy *= 2.0
        after = bh.render(tmp_path / "after.exr", FRAME).astype(np.float64)
        ratio = after.sum() / base.sum()
        light.exposure = 1.0                          # one stop more: twice again
        stop = bh.render(tmp_path / "stop.exr", FRAME).astype(np.float64).sum() / after.sum()
        print(f"Power x2: flame light x{ratio:.4f}; exposure +1: x{stop:.4f}")
        assert ratio == pytest.approx(2.0, rel=1e-3) and stop == pytest.approx(2.0, rel=1e-3)
    else:
        light.color = (0.25, 1.0, 0.45)
        after = bh.render(tmp_path / "after.exr", FRAME).astype(np.float64)
        ratio = after.sum(axis=(0, 1)) / before.sum(axis=(0, 1))
        print(f"colour (0.25, 1, 0.45): flame RGB x{np.round(ratio, 4)}")
        assert np.allclose(ratio, (0.25, 1.0, 0.45), rtol=1e-3)


CHROMA_TOL = 0.01   # rgb / sum, flame against wall (measured identical to 4 decimals on 4.5, 5.2, 5.3)


def test_flame_takes_the_lights_colour_temperature(ldrm, tmp_path):
    """With Use Temperature on, Blender tints the light by the blackbody colour; the flame follows, live: the
    flame's colour changes as the wall's does (chromaticity within CHROMA_TOL), its brightness with it."""
    scene, torch = _torch_scene(tmp_path)
    bh.cycles(scene, res=RES, samples=8)
    light = torch.data
    planes = _planes(ldrm, torch)
    others = [o for o in scene.objects if o.type == "MESH" and o not in planes]

    def flame_and_wall(tag):
        for o in others:
            o.hide_render = True
        flame = bh.render(tmp_path / f"flame_{tag}.exr", FRAME).astype(np.float64).sum(axis=(0, 1))
        for o in others:
            o.hide_render = False
        for p in planes:
            p.hide_render = True
        wall = bh.render(tmp_path / f"wall_{tag}.exr", FRAME).astype(np.float64).sum(axis=(0, 1))
        for p in planes:
            p.hide_render = False
        return flame, wall

    flame0, wall0 = flame_and_wall("off")
    light.use_temperature, light.temperature = True, 2000.0
    flame1, wall1 = flame_and_wall("2000K")
    f, w = flame1 / flame0, wall1 / wall0
    fc, wc = f / f.sum(), w / w.sum()
    print(f"2000 K: flame colour x{np.round(f, 3)}, wall x{np.round(w, 3)}; chromaticity {np.round(fc, 4)} vs "
          f"{np.round(wc, 4)}")
    assert np.abs(fc - wc).max() < CHROMA_TOL
    assert f[0] > 2.0 * f[1] > 20.0 * f[2]       # warm, not white
