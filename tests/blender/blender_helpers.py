"""Scene building and pixel reading for the Blender tests (tiny Cycles renders)."""

import contextlib
import importlib
import math
import os

import bpy
import numpy as np

MODULE = "bl_ext.user_default.ldrm"


def compat():
    """The installed extension's version shims (``compat.py``): e.g. ``bh.compat().EEVEE``, the engine id."""
    return importlib.import_module(MODULE + ".compat")


def eevee_engine():
    return compat().EEVEE


def cycles(scene, res=(64, 64), samples=16, bounces=0):
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.max_bounces = bounces
    scene.cycles.diffuse_bounces = bounces
    scene.cycles.glossy_bounces = bounces
    scene.cycles.transmission_bounces = bounces
    scene.cycles.seed = 0
    scene.render.resolution_x, scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.render.threads_mode = "FIXED"
    scene.render.threads = 2
    if scene.world is None:
        scene.world = bpy.data.worlds.new("World")
    scene.world.color = (0, 0, 0)
    # EEVEE renders the world into its reflection probe on every render: at the default 1024 that cost 1.2 of
    # 2.6 s of a 48 x 48 one-sample render in software GL (measured); the world is black, so 128 gives the
    # same (black) probe. Cycles ignores the setting.
    scene.world.probe_resolution = "128"
    bg = scene.world.node_tree.nodes.get("Background") if scene.world.node_tree else None
    if bg is not None:
        bg.inputs["Strength"].default_value = 0.0
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0


def diffuse_material(name="White", color=(0.8, 0.8, 0.8)):
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:  # Blender 4.5 (materials always have nodes from 5.0)
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    return mat


def add_mesh(name, verts, faces, mat):
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.update()
    me.materials.append(mat)
    obj = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def add_box_room(half=(3.0, 3.0, 1.5), center=(0, 0, 1.5), mat=None):
    """A closed box with inward-facing faces."""
    mat = mat or diffuse_material()
    hx, hy, hz = half
    cx, cy, cz = center
    v = [(cx + sx * hx, cy + sy * hy, cz + sz * hz) for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    # vertex index = 4*(sx>0) + 2*(sy>0) + (sz>0); faces wound to face inward
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return add_mesh("Room", v, faces, mat)


def add_uv_sphere(name, radius, mat, segments=48, rings=24, inward=True):
    verts, faces = [], []
    for i in range(rings + 1):
        th = math.pi * i / rings
        for j in range(segments):
            ph = 2 * math.pi * j / segments
            verts.append((radius * math.sin(th) * math.cos(ph), radius * math.sin(th) * math.sin(ph),
                          radius * math.cos(th)))
    for i in range(rings):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            c, d = a + segments, b + segments
            faces.append((a, c, d, b) if inward else (a, b, d, c))
    return add_mesh(name, verts, faces, mat)


def add_point_light(name="Torch", energy=100.0, location=(0, 0, 1.5), radius=0.0):
    light = bpy.data.lights.new(name, "POINT")
    light.energy = energy
    light.shadow_soft_size = radius
    obj = bpy.data.objects.new(name, light)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return obj


@contextlib.contextmanager
def plain_light_instead(obj):
    """Render with a *new* plain point light in place of the LDRM light ``obj``: the reference every "plain
    light" comparison uses (never a toggled flag of the LDRM light itself).

    ``obj``, everything parented to it (its EEVEE spots, its flame fan) and its EEVEE cluster collection are
    hidden from the render; the new light has ``obj``'s power, colour, radius and shadow setting, and is
    parented to ``obj`` at its origin, so it follows the light's motion. Everything is put back afterwards.
    """
    src = obj.data
    data = bpy.data.lights.new("Plain Reference", "POINT")
    data.energy, data.color = src.energy, tuple(src.color)
    data.shadow_soft_size, data.use_shadow = src.shadow_soft_size, src.use_shadow
    hidden = [obj, *obj.children_recursive]
    ref = bpy.data.objects.new("Plain Reference", data)
    bpy.context.scene.collection.objects.link(ref)
    ref.parent = obj
    before = [(o.hide_render, _engine_driver(o) is not None and _engine_driver(o).mute) for o in hidden]
    coll = getattr(getattr(src, "ldrm", None), "eevee_collection", None)
    coll_before = coll.hide_render if coll is not None else None
    try:
        for o in hidden:
            hide_from_renders(o)
        if coll is not None:
            coll.hide_render = True
        yield ref
    finally:
        for o, (h, muted) in zip(hidden, before):
            o.hide_render = h
            if _engine_driver(o) is not None:
                _engine_driver(o).mute = muted
        if coll is not None:
            coll.hide_render = coll_before
        bpy.data.objects.remove(ref)
        bpy.data.lights.remove(data)


def _engine_driver(ob):
    ad = ob.animation_data
    return ad.drivers.find("hide_render") if ad is not None else None


def hide_from_renders(ob):
    """*Disable in Renders* on ``ob``, also for an EEVEE helper, whose own driver would show it in EEVEE again
    (muted)."""
    if _engine_driver(ob) is not None:
        _engine_driver(ob).mute = True
    ob.hide_render = True


def render_plain(path, obj, frame=None):
    """:func:`render` with a new plain point light in place of ``obj`` (:func:`plain_light_instead`)."""
    with plain_light_instead(obj):
        return render(path, frame)


def add_camera(location, rotation, lens=30.0, pano=False):
    cam = bpy.data.cameras.new("Camera")
    if pano:
        cam.type = "PANO"
        cam.panorama_type = "EQUIRECTANGULAR"
    else:
        cam.lens = lens
    obj = bpy.data.objects.new("Camera", cam)
    obj.location = location
    obj.rotation_euler = rotation
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    return obj


def render(path, frame=None, alpha=False):
    """Render the scene to a float EXR at ``path`` and return its pixels (H, W, 3) float32, top row first
    (``alpha``: RGBA, (H, W, 4))."""
    from ldrm_addon.imageio import read_image

    scene = bpy.context.scene
    if frame is not None:
        scene.frame_set(frame)
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_mode = "RGBA" if alpha else "RGB"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    px = read_image(path)
    return px if alpha else px[..., :3]


def equirect_directions(width, height):
    """World direction of each pixel of an equirectangular camera at rotation (pi/2, 0, -pi/2): centre +X,
    +Z up (Blender's environment convention; measured)."""
    u = (np.arange(width) + 0.5)[None, :]
    v = (np.arange(height) + 0.5)[:, None]
    lon = np.pi - 2 * np.pi * u / width
    lat = np.pi / 2 - np.pi * v / height
    lon, lat = np.broadcast_arrays(lon, lat)
    return np.stack([np.cos(lat) * np.cos(lon), np.cos(lat) * np.sin(lon), np.sin(lat)], axis=-1)


def save_blend(path):
    os.makedirs(os.path.dirname(str(path)), exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(path))


def bake_for_both_engines(obj, blend_path):
    """Save the file at ``blend_path``, bake ``obj``'s LDRM (into //ldrm/ beside it) and set it up for EEVEE."""
    save_blend(blend_path)
    select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}


# ----- shared by the projection and operator tests ---------------------------------------------------------

PANO_ROTATION = (math.pi / 2, 0.0, -math.pi / 2)  # equirect_directions() gives this camera's pixel directions
REC709 = np.array([0.2126, 0.7152, 0.0722])
# Six saturated, pairwise distinct colours, one per cube face (FACE_NAMES order +X +Y +Z -X -Y -Z).
FACE_COLOURS = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 1, 1], [1, 0, 1], [1, 1, 0]], dtype=np.float64)


def luminance(px):
    return np.asarray(px, dtype=np.float64)[..., :3] @ REC709


def pano_sphere_scene(res=(128, 64), samples=4, radius=3.0, energy=1000.0):
    """A point light and an equirectangular camera at the origin inside an inward white diffuse sphere: every
    pixel sees the sphere at the same distance, square-on to the light, so a pixel's brightness is the light's
    radiance toward that pixel's direction times one constant."""
    scene = bpy.context.scene
    cycles(scene, res=res, samples=samples, bounces=0)
    add_uv_sphere("Sphere", radius, diffuse_material("White", (1.0, 1.0, 1.0)), segments=96, rings=48)
    light = add_point_light(energy=energy, location=(0.0, 0.0, 0.0))
    add_camera((0.0, 0.0, 0.0), PANO_ROTATION, pano=True)
    bpy.context.view_layer.objects.active = light
    return scene, light


def box_room_scene(res=(64, 64), samples=8, bounces=0, energy=300.0):
    """A closed 6 x 6 x 3 m box room, a point light at its centre and an ordinary camera looking at a corner."""
    scene = bpy.context.scene
    cycles(scene, res=res, samples=samples, bounces=bounces)
    add_box_room()
    light = add_point_light(energy=energy, location=(0.0, 0.0, 1.5))
    add_camera((2.5, -2.5, 1.2), (math.radians(88), 0.0, math.radians(45)), lens=12.0)
    bpy.context.view_layer.objects.active = light
    return scene, light


def coded_atlas(layout, colours=FACE_COLOURS):
    """Every atlas texel (borders included) coloured by the face its direction falls on."""
    from ldrm_addon.cubemap import face_of

    face, _, _ = face_of(layout.texel_directions())
    return colours[face].astype(np.float32)


def classify(values, colours=FACE_COLOURS):
    """Index of the nearest colour to each pixel. Pass the map's value (render with LDRM on / render off), not a
    bare render: at a face edge the filter mixes two faces' colours, and such a mix is still nearest to the
    colour that has the larger share, whereas a brightness-normalised mix of red and green would look yellow."""
    p = np.asarray(values, dtype=np.float64)[..., :3]
    d = np.linalg.norm(p[..., None, :] - colours[None, None], axis=-1)
    return d.argmin(axis=-1)


def rotation_matrix(euler_xyz):
    """The world matrix of Blender's XYZ Euler rotation (no mathutils needed in the assertions)."""
    import mathutils

    return np.array(mathutils.Euler(euler_xyz, "XYZ").to_matrix())


def select_only(obj):
    for o in bpy.context.scene.objects:
        o.select_set(False)
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def rel_diff(a, b):
    """Mean absolute difference of luminance relative to the mean luminance of both images."""
    ya, yb = luminance(a), luminance(b)
    return float(np.mean(np.abs(ya - yb)) / np.mean(0.5 * (ya + yb)))
