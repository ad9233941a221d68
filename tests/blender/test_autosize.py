"""Auto Size in Blender: the bake's map size follows the tolerance and what the camera can see, and
the choice and its reasons are recorded in the manifest and on the light."""

import json
import math

import bpy
import pytest

import blender_helpers as bh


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
    assert obj.data.ldrm.auto_size
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    m = _manifest(tmp_path, obj)
    a = m["auto_size"]
    assert a["size"] == m["parameters"]["size"] == m["layout"]["face_size"]
    assert a["tolerance"] == pytest.approx(1e-3)
    assert "pixel_angle_deg" in a and obj.data.ldrm.auto_size_info == a["summary"]


def test_a_scene_that_shows_less_gets_a_smaller_map(ldrm, tmp_path):
    """64 px looking at a wall 2 m away: a camera pixel covers about (36 deg / 64) seen from the light, so a map
    finer than ~(90 deg / that) texels per face cannot show; the size is capped there, below the tolerance's."""
    obj = _scene(tmp_path, cam_distance=1.9, res=16)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    a = _manifest(tmp_path, obj)["auto_size"]
    assert a["limited_by"] == "scene" and a["size"] < a["size_for_tolerance"]
    assert a["size"] == pytest.approx(90.0 / a["pixel_angle_deg"], rel=0.25)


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
