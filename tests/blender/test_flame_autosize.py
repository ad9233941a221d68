"""Flame Auto Size in Blender: the flame's lattice follows the fan's height on screen; the choice and
its reasons are in the manifest, on the light and in the panel."""

import json
import math
from types import SimpleNamespace

import bpy
import pytest

import blender_helpers as bh
from ldrm_addon.imageio import read_image

LENS, SENSOR, RES = 50.0, 36.0, 128
DESIGN = (64, 128)                 # the flame's settings are given at this lattice (2 steps per frame)
PX_TOL = 0.02                      # measured screen height vs the pinhole prediction (it is exact up to float32)


def _scene(tmp_path, distance, frames=(1, 1)):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frames
    bh.cycles(scene, res=(RES, RES), samples=1)
    obj = bh.add_point_light("Torch", location=(0.0, 0.0, 0.0))
    s = obj.data.ldrm_flame
    s.width, s.height = DESIGN
    s.design_width, s.design_height = DESIGN  # lengths given at the sprite's own size
    s.world_height, s.offset = 0.4, 0.0
    s.directory = str(tmp_path / "flame")
    z0 = -s.source_y * s.world_height
    cam = bh.add_camera((0.0, -distance, z0 + 0.5 * s.world_height), (math.pi / 2, 0.0, 0.0), lens=LENS)
    cam.data.sensor_width, cam.data.sensor_fit = SENSOR, "HORIZONTAL"
    bh.save_blend(tmp_path / "scene.blend")
    bh.select_only(obj)
    return scene, obj, cam


def _expected_px(distance, height=0.4):
    return height * LENS / SENSOR * RES / distance   # pinhole: the sprite faces the camera, centred


def _manifest(tmp_path):
    return json.loads((tmp_path / "flame" / "manifest.json").read_text())


def _frame_shape(tmp_path, frame=1):
    return read_image(tmp_path / "flame" / f"flame_{frame:04d}.exr").shape[:2]


def test_the_lattice_follows_the_sprite_on_screen(ldrm, tmp_path):
    scene, obj, cam = _scene(tmp_path, distance=0.5)
    assert obj.data.ldrm_flame.auto_size                     # the default
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    a = _manifest(tmp_path)["auto_size"]
    assert a["screen_px"] == pytest.approx(_expected_px(0.5), rel=PX_TOL)  # 142.2 px
    assert a["limited_by"] == "screen" and a["size"] == [72, 144] and _frame_shape(tmp_path) == (144, 72)
    assert a["design_parameters"]["height"] == DESIGN[1]
    assert obj.data.ldrm_flame.auto_size_info == a["summary"] and "142 px tall on screen" in a["summary"]
    # twice as close: twice the lattice (284.4 px -> 288), same flame in sprite units
    cam.location.y = -0.25
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    m = _manifest(tmp_path)
    assert m["auto_size"]["size"] == [144, 288] and _frame_shape(tmp_path) == (288, 144)
    assert m["parameters"]["steps_per_frame"] == 5 and m["parameters"]["radius"] == pytest.approx(10.0 * 288 / 128)


def test_far_flames_stop_at_the_models_floor_and_unseen_ones_keep_the_design(ldrm, tmp_path):
    scene, obj, cam = _scene(tmp_path, distance=2.0)         # 35.6 px on screen
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    a = _manifest(tmp_path)["auto_size"]
    assert a["limited_by"] == "model" and a["size"] == [32, 64]  # 2 steps per frame at 128 px -> 1 at 64 px
    cam.rotation_euler.z = math.pi                             # looking away
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    a = _manifest(tmp_path)["auto_size"]
    assert a["limited_by"] == "not seen" and a["size"] == list(DESIGN) and "screen_px" not in a
    cam.rotation_euler.z, cam.location.y = 0.0, -0.5           # close, but a panorama: no pixel size to follow
    cam.data.type = "PANO"
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    a = _manifest(tmp_path)["auto_size"]
    assert a["limited_by"] == "not seen" and a["summary"].startswith("64 x 128 px: a panoramic camera")


def test_an_animated_camera_gets_its_closest_frame(ldrm, tmp_path):
    scene, obj, cam = _scene(tmp_path, distance=2.0, frames=(1, 3))
    for frame, y in ((1, -2.0), (3, -0.5)):
        cam.location.y = y
        cam.keyframe_insert("location", index=1, frame=frame)
    scene.frame_set(1)
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    a = _manifest(tmp_path)["auto_size"]
    assert a["screen_px"] == pytest.approx(_expected_px(0.5), rel=PX_TOL) and a["size"] == [72, 144]
    assert scene.frame_current == 1                           # put back


def test_status_compares_with_the_design_and_auto_off_bakes_it(ldrm, tmp_path):
    scene, obj, cam = _scene(tmp_path, distance=0.5)
    status = ldrm.operators.status
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    st = status.flame_status(obj.data, scene)
    assert not st["outdated"] and st["size"] == (72, 144)     # rescaled, yet not outdated
    obj.data.ldrm_flame.radius = 7.0
    assert status.flame_status(obj.data, scene)["reasons"] == ["radius"]
    obj.data.ldrm_flame.auto_size = False
    assert status.flame_status(obj.data, scene)["reasons"] == ["radius", "auto_size"]
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    m = _manifest(tmp_path)
    assert "auto_size" not in m and _frame_shape(tmp_path) == (DESIGN[1], DESIGN[0])
    assert not status.flame_status(obj.data, scene)["outdated"] and obj.data.ldrm_flame.auto_size_info == ""


class _Layout:
    """Records what a panel draws (the panels' own draw code runs; only the layout is a stand-in)."""

    def __init__(self, lines=None):
        self.lines = [] if lines is None else lines
        self.use_property_split, self.active, self.enabled = False, True, True

    def column(self, align=False):
        return _Layout(self.lines)

    row = column

    def prop(self, data, name, **kw):
        getattr(data, name)  # a missing property fails here
        self.lines.append(("prop", name))

    def label(self, text="", icon="NONE"):
        self.lines.append(("label", text))

    def operator(self, idname, **kw):
        self.lines.append(("operator", idname))
        return SimpleNamespace()

    def operator_menu_enum(self, *args, **kw):
        self.lines.append(("menu", args[0]))

    def separator(self, **kw):
        pass


def _draw(panel, light, scene) -> tuple[list, str]:
    lay = _Layout()
    panel.draw(SimpleNamespace(layout=lay), SimpleNamespace(light=light, scene=scene))
    return [n for k, n in lay.lines if k == "prop"], " ".join(t for k, t in lay.lines if k == "label")


def test_the_panels_say_what_auto_size_chose(ldrm, tmp_path):
    scene, obj, cam = _scene(tmp_path, distance=0.5)
    s = obj.data.ldrm
    s.enabled, s.directory = True, str(tmp_path / "ldrm")
    assert bpy.ops.ldrm.bake() == {"FINISHED"} and bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    props, text = _draw(ldrm.ui.LDRM_PT_light, obj.data, scene)
    assert {"auto_size", "tolerance", "size"} <= set(props)
    assert "Auto Size: " in text and s.auto_size_info.split(":")[0] in text     # "<size> texels"
    props, text = _draw(ldrm.ui.LDRM_PT_flame, obj.data, scene)
    assert "auto_size" in props and "Auto Size: 72 x 144 px: the flame is 142 px tall on screen" in text


ALPHA_EDGE = 0.5           # the sprite's opaque part (alpha_gain 2: heat >= 0.25)
EXTENT_TOL_PX = 2.0        # rendered vs predicted height of that part: pixel filter and row rounding


def test_the_rendered_flame_is_as_tall_as_auto_size_measured(ldrm, tmp_path):
    """Cycles draws the sprite's opaque part as tall as Auto Size's screen height predicts (one plane facing the
    camera, transparent film)."""
    import numpy as np

    scene, obj, cam = _scene(tmp_path, distance=0.75)   # 94.8 px on screen
    obj.data.ldrm_flame.planes = 1
    obj.data.ldrm_flame.occlusion = 1.0  # the film's alpha shows the sprite's coverage
    scene.cycles.samples, scene.cycles.filter_width = 4, 0.01
    scene.render.film_transparent = True
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    a = _manifest(tmp_path)["auto_size"]
    sprite = read_image(tmp_path / "flame" / "flame_0001.exr")[..., 3]
    rows = np.nonzero((sprite > ALPHA_EDGE).any(axis=1))[0]
    expected = (rows[-1] - rows[0] + 1) / sprite.shape[0] * a["screen_px"]
    st = scene.render.image_settings
    st.file_format, st.color_mode, st.color_depth = "OPEN_EXR", "RGBA", "32"
    scene.render.filepath = str(tmp_path / "render.exr")
    bpy.ops.render.render(write_still=True)
    alpha = read_image(tmp_path / "render.exr")[..., 3]
    got_rows = np.nonzero((alpha > ALPHA_EDGE).any(axis=1))[0]
    got = got_rows[-1] - got_rows[0] + 1
    print(f"opaque part: rendered {got} px tall, predicted {expected:.1f} px (lattice {a['size']})")
    assert abs(got - expected) <= EXTENT_TOL_PX
