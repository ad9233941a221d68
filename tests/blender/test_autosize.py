"""Auto Size in Blender: the bake's map size follows what the picture can show (the scene's view transform and
render samples) or a typed tolerance, and what the camera can see; the choice and its reasons are recorded in
the manifest, on the light and in the panel's status."""

import json
import math

import bpy
import numpy as np
import pytest

import blender_helpers as bh
from ldrm_addon.sight import MAX_NOISE


def _scene(tmp_path, cam_distance, res=64):
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 1
    bh.cycles(scene, res=(res, res), samples=1)
    bh.add_box_room(half=(2.0, 2.0, 2.0), center=(0, 0, 0))
    obj = bh.add_point_light(location=(0, 0, 0))
    bh.add_camera((0, -cam_distance, 0), (math.pi / 2, 0, 0), lens=50)
    bh.save_blend(tmp_path / "scene.blend")
    return obj


def _manifest(tmp_path, obj):
    return json.loads((tmp_path / "ldrm" / obj.data.name / "manifest.json").read_text())


def test_auto_size_is_the_default_and_recorded(ldrm, tmp_path):
    obj = _scene(tmp_path, cam_distance=1.9)
    assert obj.data.ldrm.auto_size and obj.data.ldrm.tolerance == 0.0   # automatic tolerance
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    m = _manifest(tmp_path, obj)
    a = m["auto_size"]
    assert a["size"] == m["parameters"]["size"] == m["layout"]["face_size"]
    assert a["tolerance_from"] == "what shows" and a["tolerance"] == a["accuracy_max_error"] > 0.0
    s = a["sight"]
    assert s["view"] == "Standard" and s["bits"] == 8 and s["excess"] <= 1.0
    assert s["inputs"]["renderer"] == "cycles" and s["inputs"]["samples"] == 1 and not s["inputs"]["denoise"]
    assert s["noise"] == MAX_NOISE and s["level"] > 0.0 and "lit points" in s["level_from"]
    assert "pixel_angle_deg" in a and obj.data.ldrm.auto_size_info == a["summary"]
    status = ldrm.operators.status
    st = status.ldrm_status(obj.data, bpy.context.scene)
    why = "the render's noise (10%)" if s["worst"]["bound"] == "render noise" else "half an 8-bit step (Standard)"
    assert not st["outdated"] and st["tolerance"] == f"Tolerance {a['tolerance']:.2g}, automatic: under {why}"


def test_a_scene_that_shows_less_gets_a_smaller_map(ldrm, tmp_path):
    """64 px looking at a wall 2 m away: a camera pixel covers about (36 deg / 64) seen from the light, so a map
    finer than ~(90 deg / that) texels per face cannot show; the size is capped there, below the tolerance's."""
    obj = _scene(tmp_path, cam_distance=1.9, res=16)
    obj.data.ldrm.tolerance = 1e-3
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    a = _manifest(tmp_path, obj)["auto_size"]
    assert a["limited_by"] == "scene" and a["size"] < a["size_for_tolerance"]
    assert a["size"] == pytest.approx(90.0 / a["pixel_angle_deg"], rel=0.25)
    assert a["tolerance"] == pytest.approx(1e-3) and a["tolerance_from"] == "typed" and "sight" not in a


CURVE_TOL = 2e-3  # a view curve measured through a 16-bit PNG against the analytic one (a 16-bit step is 1.5e-5)


def test_the_view_transform_is_measured_through_blenders_colour_management(ldrm):
    scene = bpy.context.scene
    bh.cycles(scene)
    needs = ldrm.operators.scene_needs
    sight = ldrm.ldrm_addon.sight
    x = np.geomspace(1e-3, 2.0, 41)
    standard = needs.view_curve(scene)
    assert np.abs(standard(x) - sight.srgb_encode(x)).max() < CURVE_TOL
    scene.view_settings.exposure = 2.0                     # four times the light
    brighter = needs.view_curve(scene)
    assert "exposure +2" in brighter.name and np.abs(brighter(x / 4) - standard(x)).max() < CURVE_TOL
    scene.view_settings.exposure = 0.0
    scene.view_settings.view_transform = "AgX"
    agx = needs.view_curve(scene)
    assert agx.name == "AgX" and 0.18 < agx.log_slope(0.18) < 0.26 and agx.log_slope(4.0) < 0.12   # a shoulder
    assert len(bpy.data.scenes) == 1 and not [i for i in bpy.data.images if i.name.startswith(".LDRM")]


def test_the_tolerance_follows_the_scene(ldrm, tmp_path):
    """More samples (less noise) hold the map to a smaller error, so a bigger map; another view transform
    changes the display error; the light's level follows its power; a typed tolerance wins."""
    obj = _scene(tmp_path, cam_distance=1.9)
    scene = bpy.context.scene
    needs = ldrm.operators.scene_needs

    def auto():
        return needs.resolve_params(obj, scene)[1]

    few = auto()                                                        # 1 sample: noise credited up to the cap
    scene.cycles.samples = 4096
    many = auto()
    assert many["sight"]["noise"] == pytest.approx(ldrm.ldrm_addon.sight.CYCLES_NOISE / 64, rel=1e-4)
    assert few["sight"]["noise"] > many["sight"]["noise"]
    assert few["tolerance"] > many["tolerance"] and few["size_for_tolerance"] < many["size_for_tolerance"]
    scene.cycles.use_denoising = True
    assert auto()["sight"]["noise"] < many["sight"]["noise"]
    scene.cycles.use_denoising = False
    scene.view_settings.view_transform = "AgX"
    agx = auto()
    assert agx["sight"]["view"] == "AgX" and agx["sight"]["inputs"]["view_transform"] == "AgX"
    assert agx["tolerance"] != many["tolerance"]
    obj.data.energy *= 4.0
    assert auto()["sight"]["level"] == pytest.approx(4.0 * agx["sight"]["level"], rel=1e-4)
    obj.data.ldrm.tolerance = 2e-3
    typed = auto()
    assert typed["tolerance"] == pytest.approx(2e-3) and typed["tolerance_from"] == "typed"
    assert "sight" not in typed and "(typed)" in typed["summary"]


def test_a_map_sized_to_what_shows_is_outdated_when_more_would_show(ldrm, tmp_path):
    obj = _scene(tmp_path, cam_distance=1.9)
    scene = bpy.context.scene
    scene.cycles.samples = 16
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    status = ldrm.operators.status
    assert not status.ldrm_status(obj.data, scene)["outdated"]
    scene.cycles.samples = 4                                            # noisier: the map is still good
    assert not status.ldrm_status(obj.data, scene)["outdated"]
    scene.cycles.samples = 1024
    assert status.ldrm_status(obj.data, scene)["reasons"] == ["render noise"]
    scene.cycles.samples = 16
    scene.view_settings.exposure = 1.0
    assert status.ldrm_status(obj.data, scene)["reasons"] == ["view transform"]
    obj.data.ldrm.tolerance = 1e-3                                      # a typed tolerance: the artist decides
    assert not status.ldrm_status(obj.data, scene)["outdated"]


def test_typing_a_size_turns_auto_off(ldrm, tmp_path):
    obj = _scene(tmp_path, cam_distance=1.9)
    obj.data.ldrm.size = 24
    assert not obj.data.ldrm.auto_size
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    m = _manifest(tmp_path, obj)
    assert m["parameters"]["size"] == 24 and "auto_size" not in m


def test_rendered_wall_error_falls_with_the_map_size(tmp_path):
    """The report's render subset: tiny Cycles renders of a wall against a finer reference; the wall error
    falls about 4x per doubling of the face size, like the lookup error."""
    import csv
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    r = subprocess.run([sys.executable, os.path.join(root, "benchmarks", "report_render.py"), "--out",
                        str(tmp_path), "--sizes", "16,32", "--reference", "128"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = list(csv.DictReader(open(tmp_path / "ldrm_render_error.csv")))
    e16, e32 = (float(row["mean_error"]) for row in rows)
    assert 2.5 < e16 / e32 < 6.0 and e32 < 1e-2, (e16, e32)
