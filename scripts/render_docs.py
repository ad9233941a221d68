"""Render the pictures of docs/guide.md into docs/images/ (Cycles CPU; a few minutes on 2 cores).

    .venv/blender-5.2/bin/python scripts/render_docs.py [--only NAME ...] [--out docs/images]

Pictures (NAME in brackets):
- [compare]   ldrm_vs_point.png: the same room lit by an LDRM light and by a plain point light of the same power
              (paper Figures 1 and 3), with an exaggerated frequency so the patches read at a small size;
- [cubeface]  cube_face.png: the +Z face of a baked map, tone-mapped (x / (1 + x)) and sRGB-encoded;
- [flame]     flame_sprites.png: six frames of the Torch preset's flame sprite over black (ldrm_addon.flame);
- [report]    ldrm_speed_error.png: bake time against lookup error per cube size (python -m ldrm_addon report);
- [presets]   preset_<key>.png: a 160 x 120, 16-sample thumbnail per fire / light-source preset, and a
              graph of each Quake light style's power over two seconds;
- [samples]   sample_candle_table.png, sample_campfire.png: the new sample scenes, baked and rendered;
- [engines]   samples_both_engines.png: each sample scene in Cycles (left, 32 samples) and EEVEE (right, 16
              samples, after Set Up EEVEE), frame 12;
- [closeup]   corridor_torch_closeup.png: the sample corridor's near torch, its flame on the handle, close up;
- [torchwall] torch_flame_wall.png: ``ldrm.add_torch`` 30 cm in front of a grey wall it lights, as the flame's
              render tests measure it (tests/blender/test_flame_render.py), at frame 6.

Every render works on copies in build/docs/, so the repository's sample scenes stay clean.
"""

import argparse
import os
import shutil
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from blender_env import BUILD, MODULE, ROOT, bpy, exit_process, install_extension  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tests", "blender"))
import blender_helpers as bh  # noqa: E402  (the scene helpers the render tests use)

WORK = os.path.join(BUILD, "docs")


# ----- small helpers ---------------------------------------------------------------------------------------

def _ext():
    import importlib

    return importlib.import_module(MODULE)


def srgb(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def write_png(path, rgb):
    from ldrm_addon.imageio import write_image

    write_image(path, np.asarray(rgb, dtype=np.float32), bits="uint8")
    print(f"wrote {path} ({os.path.getsize(path) // 1024} KB)")


def read_png(path):
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    return buf.get_pixels(oiio.FLOAT)[..., :3]


def cycles(scene, res, samples):
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = True
    scene.cycles.denoiser = "OPENIMAGEDENOISE"
    scene.cycles.max_bounces = 3
    scene.cycles.diffuse_bounces = 2
    scene.cycles.seed = 0
    scene.render.resolution_x, scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.compression = 100
    scene.view_settings.view_transform = "AgX"


def render(scene, path):
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    print(f"wrote {path} ({os.path.getsize(path) // 1024} KB)")


def fresh(name):
    """An empty file saved as build/docs/<name>.blend (bakes go to //ldrm/ beside it)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    os.makedirs(WORK, exist_ok=True)
    path = os.path.join(WORK, name + ".blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return bpy.context.scene


def stage(scene, lights, frames=(12, 12)):
    """A back wall, a floor and three objects that catch light and shadow, a camera; light(s) at the centre."""
    sys.path.insert(0, os.path.join(ROOT, "sample_blends"))
    import make_samples as ms

    scene.frame_start, scene.frame_end = frames
    wall = ms.stone_material("Stone", scale=1.6, bump=0.35)
    floor = ms.stone_material("Floor", base=(0.25, 0.23, 0.21), scale=1.2, bump=0.5)
    ms.box("Floor", (6.0, 6.0, 0.2), (0, 0, -0.1), floor)
    ms.box("Back Wall", (6.0, 0.2, 3.0), (0, 1.6, 1.5), wall)
    ms.box("Side Wall", (0.2, 6.0, 3.0), (-2.2, 0, 1.5), wall)
    crate = ms.plain_material("Crate", (0.35, 0.22, 0.12), 0.8)
    ms.box("Crate", (0.5, 0.5, 0.5), (0.9, 0.6, 0.25), crate, rotation=(0, 0, 0.4))
    ms.cylinder("Pillar", 0.15, 2.2, (-0.9, 0.5, 1.1), wall)
    cam = bpy.data.cameras.new("Camera")
    cam.lens = 24.0
    obj = bpy.data.objects.new("Camera", cam)
    obj.location = (0.0, -3.4, 1.3)
    obj.rotation_euler = (np.radians(82), 0, 0)
    scene.collection.objects.link(obj)
    scene.camera = obj
    scene.world = bpy.data.worlds.new("Night")
    scene.world.color = (0, 0, 0)
    if scene.world.node_tree:
        scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    return ms


def point_light(name, location, energy, radius=0.05):
    return bh.add_point_light(name, energy, location, radius)


# ----- the pictures ----------------------------------------------------------------------------------------

def do_compare(out):
    """Paper Figures 1 / 3: LDRM beside a plain point light of the same power, same scene, same frame."""
    scene = fresh("compare")
    stage(scene, None)
    cycles(scene, (320, 240), 32)
    obj = point_light("Fire", (0.0, 0.2, 1.0), 220.0)
    s = obj.data.ldrm
    s.enabled = True
    s.auto_size, s.size = False, 128
    s.frequency, s.contrast, s.depth, s.t_min, s.t_max = 4.0, 3.0, 0.9, 1300.0, 2300.0
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    scene.frame_set(12)
    left = os.path.join(WORK, "compare_ldrm.png")
    render(scene, left)
    # The same light as a plain point light of the map's mean colour: only the direction and time variation
    # differ (the map's mean luminance is 1, so the power is the same).
    from ldrm_addon.blackbody import LUMINANCE_REC709
    from ldrm_addon.ldrm import LdrmGenerator

    params = _ext().operators.properties.ldrm_params(obj.data, scene)
    atlas = LdrmGenerator(params).frame(12).reshape(-1, 3).mean(axis=0)
    s.enabled = False
    obj.data.color = tuple(float(c) for c in atlas / atlas.max())
    obj.data.energy = 220.0 * float(atlas.max() / np.dot(atlas, LUMINANCE_REC709))
    right = os.path.join(WORK, "compare_point.png")
    render(scene, right)
    a, b = read_png(left), read_png(right)
    gap = np.ones((a.shape[0], 4, 3), np.float32)
    write_png(os.path.join(out, "ldrm_vs_point.png"), np.concatenate([a, gap, b], axis=1))


def do_cubeface(out):
    from ldrm_addon import presets
    from ldrm_addon.ldrm import LdrmGenerator

    gen = LdrmGenerator(presets.get("torch").ldrm_params(size=128))
    atlas = gen.frame(12)
    faces = gen.layout.to_manifest()["faces"]
    x, y, w, h = faces["+Z"]["rect"]
    face = atlas[y:y + h, x:x + w]
    face = face / (1.0 + face)  # Reinhard: the map is HDR (mean luminance 1)
    write_png(os.path.join(out, "cube_face.png"), srgb(face))
    full = atlas / (1.0 + atlas)
    write_png(os.path.join(out, "cube_atlas.png"), srgb(full))


def do_flame(out):
    from ldrm_addon import presets
    from ldrm_addon.flame import FlameSequence, flame_rgba

    p = presets.get("torch").flame_params()
    seq = FlameSequence(p)
    tiles = []
    for f in (1, 5, 9, 13, 17, 21):
        rgba, _ = flame_rgba(seq.heat(f), p)
        tiles.append(srgb(rgba[..., :3]))  # premultiplied over black: the colour is the emission
        tiles.append(np.zeros((p.height, 2, 3), np.float32))
    write_png(os.path.join(out, "flame_sprites.png"), np.concatenate(tiles[:-1], axis=1))


def do_report(out):
    tmp = os.path.join(WORK, "report")
    subprocess.run([sys.executable, "-m", "ldrm_addon", "report", "--quick", "--out", tmp], cwd=ROOT, check=True)
    shutil.copyfile(os.path.join(tmp, "ldrm_speed_error.png"), os.path.join(out, "ldrm_speed_error.png"))
    print(f"wrote {os.path.join(out, 'ldrm_speed_error.png')}")


def style_graph(style, size=(160, 120)):
    """Power of a Quake style over two seconds as bars, 'm' (normal) marked by a line."""
    from ldrm_addon.presets import quake_style_curve

    w, h = size
    img = np.full((h, w, 3), 0.08, np.float32)
    v = quake_style_curve(style, np.arange(w), w / 2.0)  # two seconds across the width
    top = 10
    scale = (h - top - 4) / 2.0
    for x, val in enumerate(v):
        y0 = int(round(h - 4 - val * scale))
        img[y0:h - 4, x] = (0.35, 0.2, 0.08)
        img[max(0, y0 - 1):y0 + 2, x] = (1.0, 0.62, 0.25)
    img[int(round(h - 4 - scale)), ::3] = (0.6, 0.6, 0.6)  # 'm': the light's own power
    return img


def do_presets(out):
    ext = _ext()
    from ldrm_addon import presets

    for key, p in presets.PRESETS.items():
        path = os.path.join(out, f"preset_{key}.png")
        if p.category == "style":
            write_png(path, style_graph(p.light_style))
            continue
        scene = fresh(f"preset_{key}")
        stage(scene, None, frames=(24, 24))
        cycles(scene, (160, 120), 16)
        scene.view_settings.exposure = {"candle": 2.5}.get(key, 0.0)
        obj = point_light(p.label, (0.0, 0.3, 0.9), 100.0)
        ext.operators.presets.apply_preset(obj, scene, key)
        obj.data.ldrm.auto_size, obj.data.ldrm.size = False, 64
        obj.data.ldrm_flame.couple_intensity = False  # one frame: nothing to couple to
        if key in ("candle",):
            obj.location.z = 0.4
        assert bpy.ops.ldrm.bake() == {"FINISHED"}
        if obj.data.ldrm_flame.enabled:
            ext.operators.flame.bake_flame_for(obj, scene)
        scene.frame_set(24)
        render(scene, path)


def _bake_sample(scene):
    """Bake every LDRM light of the open sample and its flame (uncoupled: the picture shows the rest power)."""
    ext = _ext()
    assert bpy.ops.ldrm.bake(all_lights=True) == {"FINISHED"}
    for obj in ext.operators.common.ldrm_light_objects(scene):
        if obj.data.ldrm_flame.enabled:
            obj.data.ldrm_flame.couple_intensity = False
            ext.operators.flame.bake_flame_for(obj, scene)


def _open_sample(name, copy_name, bake: bool):
    """Open a copy of sample_blends/<name>.blend (bakes go beside the copy), frame 12 only; bake it if asked."""
    os.makedirs(WORK, exist_ok=True)
    blend = os.path.join(WORK, copy_name + ".blend")
    shutil.copyfile(os.path.join(ROOT, "sample_blends", name + ".blend"), blend)
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 12, 12
    if bake:
        _bake_sample(scene)
    return scene


def do_samples(out):
    for name in ("candle_table", "campfire"):
        scene = _open_sample(name, name, bake=True)
        scene.cycles.samples = 32
        scene.render.resolution_x, scene.render.resolution_y = 320, 180
        scene.render.image_settings.compression = 100
        scene.frame_set(12)
        render(scene, os.path.join(out, f"sample_{name}.png"))


def do_engines(out):
    """Each sample scene at frame 12 in Cycles and in EEVEE (after Set Up EEVEE), side by side, one row each."""
    from ldrm_addon.imageio import read_image, write_image

    rows = []
    for name in ("torch_corridor", "candle_table", "campfire"):
        scene = _open_sample(name, f"{name}_engines", bake=True)
        assert bpy.ops.ldrm.eevee_enable(all_lights=True) == {"FINISHED"}
        scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 320, 180, 100
        scene.render.image_settings.file_format = "PNG"
        pair = []
        for engine in ("CYCLES", _ext().compat.EEVEE):
            scene.render.engine = engine
            scene.cycles.samples, scene.eevee.taa_render_samples = 32, 16
            scene.frame_set(12)
            path = os.path.join(WORK, f"{name}_{engine.lower()}.png")
            render(scene, path)
            pair.append(read_image(path)[..., :3])
        rows.append(np.concatenate([pair[0], np.ones((180, 4, 3), np.float32), pair[1]], axis=1))
    sheet = np.concatenate([np.concatenate([r, np.ones((4, r.shape[1], 3), np.float32)]) for r in rows])[:-4]
    path = os.path.join(out, "samples_both_engines.png")
    write_image(path, sheet.astype(np.float32))
    print(f"wrote {path} ({os.path.getsize(path) // 1024} KB)")


def do_closeup(out):
    scene = _open_sample("torch_corridor", "corridor_closeup", bake=False)
    torch = scene.objects["Torch"]
    cam = scene.camera
    # a third of the way down the corridor, looking at the near torch on the left wall from the room
    target = torch.matrix_world.translation.copy()
    target.z -= 0.05
    cam.location = (target.x + 1.25, target.y - 1.1, target.z - 0.05)
    cam.rotation_euler = (target - cam.location).to_track_quat("-Z", "Y").to_euler()
    cam.data.lens = 35.0
    scene.render.resolution_x, scene.render.resolution_y = 320, 240
    scene.view_settings.exposure = -2.0   # the wall 10 cm behind the flame would be white at the sample's exposure
    _bake_sample(scene)
    scene.cycles.samples = 32
    scene.render.image_settings.compression = 100
    scene.frame_set(12)
    render(scene, os.path.join(out, "corridor_torch_closeup.png"))


def do_torchwall(out):
    sys.path.insert(0, os.path.join(ROOT, "sample_blends"))
    import make_samples as ms

    scene = fresh("torch_wall")
    scene.frame_start, scene.frame_end = 1, 8
    grey = ms.plain_material("Grey Plaster", (0.5, 0.5, 0.5), 0.9)
    ms.box("Wall", (3.0, 0.1, 3.0), (0.0, 0.05, 1.0), grey)
    ms.box("Floor", (3.0, 3.0, 0.1), (0.0, -1.0, -0.55), grey)
    scene.cursor.location = (0.0, -0.3, 0.0)
    cam = bpy.data.cameras.new("Camera")
    cam.lens = 50.0
    cam_obj = bpy.data.objects.new("Camera", cam)
    cam_obj.location = (0.35, -1.6, 0.15)
    cam_obj.rotation_euler = (np.radians(87), 0.0, np.radians(12))
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    scene.world = bpy.data.worlds.new("Night")
    scene.world.color = (0, 0, 0)
    cycles(scene, (240, 320), 32)
    # exposed for the wall (about 35 at 30 cm from the torch's 250 W): the flame, ~10-100x brighter, burns
    # white-yellow as in a photograph
    scene.view_settings.exposure = -5.5
    assert bpy.ops.ldrm.add_torch(eevee=False) == {"FINISHED"}
    scene.frame_set(6)
    render(scene, os.path.join(out, "torch_flame_wall.png"))


JOBS = {"compare": do_compare, "cubeface": do_cubeface, "flame": do_flame, "report": do_report,
        "presets": do_presets, "samples": do_samples, "engines": do_engines, "closeup": do_closeup,
        "torchwall": do_torchwall}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", choices=list(JOBS), default=None)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "images"))
    args = ap.parse_args(argv)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    install_extension()
    for name in args.only or list(JOBS):
        t0 = time.perf_counter()
        JOBS[name](out)
        print(f"[{name}] {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    exit_process(main())
