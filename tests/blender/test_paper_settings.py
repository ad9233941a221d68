"""``ldrm.paper_settings``: the paper's shadow and sample parameters mapped onto Cycles and EEVEE settings."""

import os
import re

import bpy
import numpy as np
import pytest

import blender_helpers as bh

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DOC = os.path.join(ROOT, "docs", "design.md")
# The goal: the 10-90 % penumbra width is within 20 % of the geometric prediction. Measured here: Cycles 0.998-1.01
# x, EEVEE (4 rays, 16 steps) 1.02-1.03 x.
PENUMBRA_TOL = 0.20
# Geometry of the penumbra scene: light 2 m above the floor, occluder edge 1 m above it.
LIGHT_H, OCC_H = 2.0, 1.0
STRIP = 0.8   # floor strip seen by the camera, metres
PX = 128


def _ldrm_light(tmp_path, spots=8):
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    obj = bh.add_point_light(energy=100.0, location=(0.0, 0.0, 1.0))
    obj.data.ldrm.size = 8
    obj.data.ldrm.directory = str(tmp_path / "bake")
    obj.data.ldrm.eevee_spots = spots
    obj.data.ldrm.eevee_method = "SPOTS"
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    return scene, obj


def _get(owner, path):
    for part in path.split("."):
        owner = getattr(owner, part)
    return owner


@pytest.mark.parametrize("level", ["LOW", "MEDIUM", "HIGH"])
def test_each_level_sets_both_engines_and_every_ldrm_light(ldrm, tmp_path, level):
    ps = ldrm.operators.paper_settings
    scene, obj = _ldrm_light(tmp_path)
    plain = bh.add_point_light(name="Plain", energy=10.0)
    plain_radius = plain.data.shadow_soft_size
    assert bpy.ops.ldrm.paper_settings(quality=level) == {"FINISHED"}
    p = ps.LEVELS[level]
    n = p["shadow_samples"]
    # Cycles: one shadow ray per path sample, the exact count
    assert scene.cycles.samples == n and not scene.cycles.use_adaptive_sampling
    # EEVEE: about n shadow rays per pixel, hard at one sample
    taa, rays = scene.eevee.taa_render_samples, scene.eevee.shadow_ray_count
    assert n <= taa * rays < n + rays and rays == min(4, n)
    assert scene.eevee.shadow_step_count == (1 if n == 1 else 16)
    aa = 1.5 if p["anti_aliasing"] else 0.01
    assert scene.cycles.filter_width == pytest.approx(aa) and scene.render.filter_size == pytest.approx(aa)
    spots = [o.data for o in obj.children]
    for la in [obj.data, *spots]:
        assert la.shadow_soft_size == pytest.approx(p["penumbra_radius"])
        assert la.use_absolute_resolution
        assert la.shadow_maximum_resolution == pytest.approx(2.0 / p["shadow_map"])
    assert obj.data.ldrm.size == p["map_size"] and obj.data.ldrm.eevee_spots == p["eevee_spots"]
    for path, value in ps.scene_values(level).items():
        assert _get(scene, path) == pytest.approx(value)
    assert plain.data.shadow_soft_size == plain_radius  # not an LDRM light: left alone


def test_the_documented_table_is_what_the_operator_applies(ldrm):
    ps = ldrm.operators.paper_settings
    text = open(DOC, encoding="utf-8").read()
    rows = {}
    for line in text.splitlines():
        m = re.match(r"^\|\s*\*\*(LOW|MEDIUM|HIGH)\*\*\s*\|(.*)\|\s*$", line)
        if m:
            rows[m.group(1)] = [c.strip() for c in m.group(2).split("|")]
    assert set(rows) == set(ps.LEVELS), "docs/design.md must list every quality level"
    for level, cells in rows.items():
        p = ps.LEVELS[level]
        taa, rays, steps = ps.eevee_shadow_sampling(p["shadow_samples"])
        want = [str(p["shadow_samples"]), f"{p['penumbra_radius']:g}", str(p["shadow_map"]),
                "on" if p["anti_aliasing"] else "off", str(p["map_size"]), str(p["eevee_spots"]),
                f"{taa} x {rays} rays, {steps} steps"]
        assert cells[:len(want)] == want, f"{level}: the doc says {cells}, the operator applies {want}"


def test_undo_restores_the_previous_values(ldrm, tmp_path):
    scene, obj = _ldrm_light(tmp_path)
    scene.cycles.samples = 77
    scene.eevee.taa_render_samples = 5
    obj.data.shadow_soft_size = 0.33
    bpy.ops.ed.undo_push(message="before paper settings")
    snap = lambda: (bpy.context.scene.cycles.samples, bpy.context.scene.eevee.taa_render_samples,  # noqa: E731
                    bpy.context.scene.render.filter_size, bpy.data.lights["Torch"].shadow_soft_size,
                    bpy.data.lights["Torch"].shadow_maximum_resolution, bpy.data.lights["Torch"].ldrm.size)
    before = snap()
    assert bpy.ops.ldrm.paper_settings(quality="HIGH") == {"FINISHED"}
    # In the UI the operator's UNDO flag pushes this step; a background process has no window to do it.
    bpy.ops.ed.undo_push(message="Paper Settings")
    assert snap() != before
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert snap() == before


# ----- the penumbra follows the setting ---------------------------------------------------------------------

def _penumbra_scene():
    scene = bpy.context.scene
    bh.cycles(scene, res=(PX, 32), samples=16)
    white = bh.diffuse_material("W", (1.0, 1.0, 1.0))
    bh.add_mesh("Floor", [(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)], [(0, 1, 2, 3)], white)
    occ = bh.add_mesh("Occluder", [(-4, -4, OCC_H), (0, -4, OCC_H), (0, 4, OCC_H), (-4, 4, OCC_H)],
                      [(0, 1, 2, 3)], white)
    obj = bh.add_point_light(energy=1000.0, location=(0.0, 0.0, LIGHT_H))
    obj.data.ldrm.enabled = True  # the operator sets LDRM lights
    cam = bpy.data.cameras.new("Ortho")
    cam.type, cam.ortho_scale, cam.clip_start = "ORTHO", STRIP, 0.01
    co = bpy.data.objects.new("Ortho", cam)
    co.location = (0.0, 0.0, 0.5)
    scene.collection.objects.link(co)
    scene.camera = co
    return scene, obj, occ


def _width_10_90(shadowed, lit):
    """10-90 % width (m) of the shadow edge across the strip, from the render over the unoccluded render."""
    prof = (bh.luminance(shadowed) / bh.luminance(lit)).mean(axis=0)
    xs = (np.arange(PX) + 0.5) / PX * STRIP - STRIP / 2

    def cross(level):
        k = int(np.argmax(prof >= level))
        return xs[k - 1] + (level - prof[k - 1]) / (prof[k] - prof[k - 1]) * (xs[k] - xs[k - 1])

    return float(cross(0.9) - cross(0.1))


def test_penumbra_width_follows_the_setting_in_both_engines(ldrm, tmp_path):
    ps = ldrm.operators.paper_settings
    scene, obj, occ = _penumbra_scene()
    occ.hide_render = True
    lit = bh.render(tmp_path / "lit.exr")  # normalises the cos / r^2 fall-off away (same in both engines)
    occ.hide_render = False
    widths = {}
    for level in ("MEDIUM", "HIGH"):
        assert bpy.ops.ldrm.paper_settings(quality=level) == {"FINISHED"}
        r = obj.data.shadow_soft_size
        pred = ps.predicted_penumbra(r, LIGHT_H - OCC_H, LIGHT_H)
        scene.render.engine = "CYCLES"
        widths[("Cycles", level)] = (_width_10_90(bh.render(tmp_path / f"c_{level}.exr"), lit), pred)
    # EEVEE: the width depends on the radius and the 4 rays x 16 steps the level sets, not on the TAA count
    # (measured 1.02 / 1.03 / 1.00 x the prediction at 4 / 16 / 64 samples; later 1.032 / 1.006 / 1.009 at
    # 1 / 2 / 4 on Blender 5.2), so one 2-sample render suffices.
    scene.render.engine = bh.eevee_engine()
    scene.eevee.taa_render_samples = 2
    widths[("EEVEE", "HIGH")] = (_width_10_90(bh.render(tmp_path / "e_HIGH.exr"), lit), pred)
    for (engine, level), (w, pred) in widths.items():
        print(f"{engine} {level}: 10-90 % penumbra {w:.4f} m, predicted {pred:.4f} m ({w / pred:.3f} x)")
    for (engine, level), (w, pred) in widths.items():
        assert w == pytest.approx(pred, rel=PENUMBRA_TOL), f"{engine} {level}"
    # and the one-sample level is hard
    assert bpy.ops.ldrm.paper_settings(quality="LOW") == {"FINISHED"}
    scene.render.engine = "CYCLES"
    assert _width_10_90(bh.render(tmp_path / "c_LOW.exr"), lit) < 2 * STRIP / PX
