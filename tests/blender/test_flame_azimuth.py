"""The flame from every side: no seam along its axis, no mirrored copies, whatever the camera's azimuth.

The flame alone over black (Cycles, 4 samples, an orthographic camera circling it). Per azimuth:

* ``shape``: mean |render - the sprite seen face-on| / mean of the latter. What a fan adds: copies of the sprite,
  squeezed by the planes' angles, some of them mirrored (a plane seen from its back);
* ``mirror``: how much more left-right symmetric the render is than the sprite itself (mirrored copies side by
  side make a symmetric "rabbit ears" shape), in [-1, 1];
* ``seam``: the axis column against the columns two pixels either side, relative to the flame's mean, minus
  the same of the sprite (a flame is brightest on its axis anyway).

With *Face Camera* (the default) one plane turns to the camera, so every azimuth shows the sprite face-on: all
three stay within the render noise (SHAPE_MAX, MIRROR_MAX, SEAM_MAX). The fan of crossing planes is measured
beside it (printed, the numbers behind choosing Face Camera).
"""

import math

import bpy
import numpy as np

import blender_helpers as bh

SPRITE = (32, 64)
RES = (48, 72)
FRAME = 2
AZIMUTHS = (0, 30, 45, 60, 90, 135, 200)   # degrees around the flame
SHAPE_MAX = 0.05     # Cycles noise and pixel filtering of the same face-on sprite (measured <= 0.02)
MIRROR_MAX = 0.05
SEAM_MAX = 0.05


def _scene(tmp_path, face_camera):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 3
    obj = bh.add_point_light("Torch", energy=100.0, location=(0.0, 0.0, 0.0))
    s = obj.data.ldrm_flame
    s.width, s.height = SPRITE
    s.design_width, s.design_height = 64, 128     # the torch's flame, scaled to this sprite
    s.planes, s.face_camera = 3, face_camera
    s.directory = str(tmp_path / "flame")
    cam = bh.add_camera((0.0, -3.0, 0.0), (math.pi / 2, 0.0, 0.0))
    cam.data.type = "ORTHO"
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    z = [v.co.z for v in s.mesh.vertices]
    cam.data.ortho_scale = 1.1 * (max(z) - min(z))
    cam.location.z = 0.5 * (min(z) + max(z))
    bh.cycles(scene, res=RES, samples=4)
    scene.cycles.filter_width = 0.5
    return scene, obj, cam


def _look_from(cam, azimuth_deg):
    a = math.radians(azimuth_deg)
    cam.location.x, cam.location.y = 3.0 * math.sin(a), -3.0 * math.cos(a)
    cam.rotation_euler = (math.pi / 2, 0.0, a)


def _symmetry(img):
    flip = img[:, ::-1]
    return 1.0 - np.abs(img - flip).sum() / max((img + flip).sum(), 1e-30)


def _seam(img):
    c = img.shape[1] // 2
    cols = img.mean(axis=0)
    return abs(0.5 * (cols[c - 1] + cols[c]) - 0.5 * (cols[c - 3] + cols[c + 2])) / max(img.mean(), 1e-30)


def _metrics(img, ref):
    """(shape, mirror, seam) of ``img`` against ``ref``, both normalised to their total light."""
    img, ref = img / img.sum(), ref / ref.sum()
    shape = float(np.abs(img - ref).mean() / ref.mean())
    return shape, float(_symmetry(img) - _symmetry(ref)), float(_seam(img) - _seam(ref))


def _renders(tmp_path, cam, label):
    out = {}
    for az in AZIMUTHS:
        _look_from(cam, az)
        out[az] = bh.luminance(bh.render(tmp_path / f"{label}_{az}.exr", FRAME)).astype(np.float64)
    return out


def _sprite_face_on(ldrm, tmp_path, scene, obj, cam):
    """The reference: one plane, not turning, seen square-on."""
    s = obj.data.ldrm_flame
    s.face_camera, s.planes = False, 1
    _look_from(cam, 0)
    ref = bh.luminance(bh.render(tmp_path / "ref.exr", FRAME)).astype(np.float64)
    return ref


def test_face_camera_shows_the_same_flame_from_every_azimuth(ldrm, tmp_path):
    scene, obj, cam = _scene(tmp_path, face_camera=True)
    planes = ldrm.operators.flame.fan_planes(obj)
    assert len(planes) == 1 and planes[0].constraints["LDRM Face Camera"].target == cam
    tree = obj.data.ldrm_flame.material.node_tree
    assert tree.animation_data is None or not tree.animation_data.drivers   # a constraint, no driver
    facing = _renders(tmp_path, cam, "facing")
    ref = _sprite_face_on(ldrm, tmp_path, scene, obj, cam)
    # the fan of three crossing planes, for comparison (same bake)
    obj.data.ldrm_flame.planes = 3
    fan = _renders(tmp_path, cam, "fan")
    worst = np.zeros(3)
    for az in AZIMUTHS:
        f, g = _metrics(facing[az], ref), _metrics(fan[az], ref)
        worst = np.maximum(worst, np.abs(f))
        print(f"azimuth {az:3d}: face camera shape {f[0]:.3f} mirror {f[1]:+.3f} seam {f[2]:.3f} | "
              f"3-plane fan shape {g[0]:.3f} mirror {g[1]:+.3f} seam {g[2]:.3f}")
    # the fan's total light is the flame's from every side too (the radiance divides by 2N/pi planes shown)
    # Candidate 2, measured only: the fan with its planes offset in time (plane k shows frame FRAME - 1 + k),
    # so no two planes show the same sprite.
    mat = obj.data.ldrm_flame.material
    for k, plane in enumerate(ldrm.operators.flame.fan_planes(obj)):
        m = mat.copy()
        m.node_tree.nodes["Flame Sprite"].image_user.frame_offset += k - 1
        plane.material_slots[0].link = "OBJECT"
        plane.material_slots[0].material = m
    offset = _renders(tmp_path, cam, "offset")
    for az in AZIMUTHS:
        g = _metrics(offset[az], ref)
        print(f"azimuth {az:3d}: 3-plane fan offset in time: shape {g[0]:.3f} mirror {g[1]:+.3f} seam {g[2]:.3f}")
    ratio = [fan[az].sum() / facing[az].sum() for az in AZIMUTHS]
    print(f"total light, fan / face camera: {np.round(ratio, 3)} (mean {np.mean(ratio):.3f})")
    assert worst[0] < SHAPE_MAX and abs(worst[1]) < MIRROR_MAX and abs(worst[2]) < SEAM_MAX
    assert 0.85 < np.mean(ratio) < 1.15


def test_face_camera_without_a_camera_falls_back_to_the_fan(ldrm, tmp_path):
    scene, obj, cam = _scene(tmp_path, face_camera=True)
    scene.camera = None
    assert bpy.ops.ldrm.bake_flame() == {"FINISHED"}
    planes = ldrm.operators.flame.fan_planes(obj)
    assert len(planes) == 3 and not any(p.constraints for p in planes)
    scene.camera = cam
    obj.data.ldrm_flame.face_camera = True      # a live change rebuilds it
    obj.data.ldrm_flame.planes = 3
    assert len(ldrm.operators.flame.fan_planes(obj)) == 1
