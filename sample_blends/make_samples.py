"""Generate the sample scenes in this folder (run from the repository root, after scripts/bootstrap.sh), with the
OLDEST supported Blender line, so every supported line opens them without a "newer Blender" warning:

    .venv/blender-4.5/bin/python sample_blends/make_samples.py

- torch_corridor.blend: a torch-lit stone corridor with bump-mapped walls, like the paper's Figure 5.
- candle_table.blend: a candle (the Candle preset, with its flame) on a wooden table in a plastered room.
- campfire.blend: a campfire lit by three LDRM lights of one fire (the Campfire preset) that share one bake,
  each turned another way, with stones, logs, a tent and trees to catch the dancing shadows.

Materials are procedural and nothing is packed, so the files stay small (compressed).

The scenes reference no baked files; open one and press Bake LDRM (or run scripts/render_sample.py). Each has a
"Bounce Light" volume probe over its room, baked once for EEVEE (Cycles ignores it): EEVEE's screen-space ray
tracing finds only the bounce light the camera sees, so without it EEVEE's picture is a quarter darker.
"""

import math
import os
import shutil
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
from blender_env import bpy, exit_process, install_extension  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))


def stone_material(name, base=(0.32, 0.28, 0.24), scale=6.0, bump=0.6):
    """Procedural stone: noise-varied albedo and a Voronoi + noise bump (the paper's bump-mapped walls)."""
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:  # Blender < 5.0 (use_nodes is deprecated in 5.0, where materials always have nodes)
        mat.use_nodes = True
    nt = mat.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = 0.85
    coord = nt.nodes.new("ShaderNodeTexCoord")
    vor = nt.nodes.new("ShaderNodeTexVoronoi")
    vor.feature = "DISTANCE_TO_EDGE"
    vor.inputs["Scale"].default_value = scale
    noise = nt.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = scale * 4
    noise.inputs["Detail"].default_value = 6.0
    nt.links.new(coord.outputs["Object"], vor.inputs["Vector"])
    nt.links.new(coord.outputs["Object"], noise.inputs["Vector"])
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (*[c * 0.55 for c in base], 1.0)
    ramp.color_ramp.elements[1].color = (*base, 1.0)
    nt.links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    nt.links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    mortar = nt.nodes.new("ShaderNodeMath")
    mortar.operation = "MINIMUM"
    mortar.inputs[1].default_value = 0.08
    nt.links.new(vor.outputs["Distance"], mortar.inputs[0])
    height = nt.nodes.new("ShaderNodeMath")
    height.operation = "MULTIPLY_ADD"
    nt.links.new(mortar.outputs[0], height.inputs[0])
    height.inputs[1].default_value = 10.0
    nt.links.new(noise.outputs["Fac"], height.inputs[2])
    bump_node = nt.nodes.new("ShaderNodeBump")
    bump_node.inputs["Strength"].default_value = bump
    bump_node.inputs["Distance"].default_value = 0.05
    nt.links.new(height.outputs[0], bump_node.inputs["Height"])
    nt.links.new(bump_node.outputs["Normal"], bsdf.inputs["Normal"])
    return mat


def plain_material(name, color, roughness=0.7, metallic=0.0):
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:  # Blender < 5.0 (use_nodes is deprecated in 5.0, where materials always have nodes)
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    return mat


def box(name, size, location, mat, rotation=(0, 0, 0)):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=location, rotation=rotation)
    obj = bpy.context.active_object
    obj.name = name
    obj.scale = size
    bpy.ops.object.transform_apply(location=False, rotation=False, scale=True)  # metric texture coordinates
    obj.data.materials.append(mat)
    return obj


def cylinder(name, radius, depth, location, mat, rotation=(0, 0, 0), vertices=24):
    bpy.ops.mesh.primitive_cylinder_add(radius=radius, depth=depth, location=location, rotation=rotation,
                                        vertices=vertices)
    obj = bpy.context.active_object
    obj.name = name
    obj.data.materials.append(mat)
    # smooth sides, flat caps: smooth rims would tilt the side's normals towards a light above the cap, which
    # Cycles then lights through the cap (it shades by normal) and EEVEE shadows (by geometry)
    bpy.ops.object.shade_smooth_by_angle(angle=math.radians(60.0))
    return obj


def render_settings(scene, res=(480, 270), samples=48):
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = True
    scene.cycles.max_bounces = 4
    scene.cycles.diffuse_bounces = 3
    scene.cycles.glossy_bounces = 2
    scene.cycles.use_denoising = True
    scene.cycles.denoiser = "OPENIMAGEDENOISE"
    scene.cycles.sample_clamp_indirect = 2.0  # no fireflies from the small, bright torch lights
    scene.cycles.seed = 0
    scene.render.resolution_x, scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.fps = 24
    scene.frame_start, scene.frame_end = 1, 48
    scene.render.image_settings.file_format = "PNG"
    # EEVEE (an artist may switch): screen-space ray tracing with fast GI, so the bounce light that Cycles' diffuse
    # bounces give shows there too
    scene.eevee.use_raytracing = True
    scene.eevee.ray_tracing_method = "SCREEN"
    scene.eevee.use_fast_gi = True
    scene.eevee.fast_gi_method = "GLOBAL_ILLUMINATION"
    scene.view_settings.view_transform = "AgX"
    scene.view_settings.exposure = 0.0
    scene.world = bpy.data.worlds.new("Night")
    scene.world.color = (0.0, 0.0, 0.0)
    if scene.world.node_tree:
        scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0


# The torch's light sits this far above the top of its handle, inside the flame; the flame's base (its heat
# source, Base Offset below the light) sits FLAME_SINK into the handle's top, so the flame burns from it.
TORCH_LIGHT_ABOVE = 0.08
FLAME_SINK = 0.005


def torch(name, location, facing, wood, iron, energy=120.0, seed=0):
    """A wall torch: a tilted wooden handle in an iron bracket, and an LDRM point light in the flame on its top."""
    tilt = math.radians(25)
    yaw = math.atan2(facing[1], facing[0])
    x, y, z = location
    length = 0.45
    handle = cylinder(f"{name} Handle", 0.03, length, (x, y, z), wood, rotation=(0, tilt, yaw))
    handle.rotation_mode = "XYZ"  # tilt about Y first, then turn about Z to face
    handle.rotation_euler = (0, tilt, yaw)
    cylinder(f"{name} Bracket", 0.045, 0.06, (x - 0.06 * facing[0], y - 0.06 * facing[1], z - 0.05), iron)
    # the handle's top end: half its length along its axis, tilted toward the room
    reach, rise = 0.5 * length * math.sin(tilt), 0.5 * length * math.cos(tilt)
    top = (x + reach * facing[0], y + reach * facing[1], z + rise)
    head = (top[0], top[1], top[2] + TORCH_LIGHT_ABOVE)
    light = bpy.data.lights.new(name, "POINT")
    light.energy = energy
    light.color = (1.0, 1.0, 1.0)
    light.shadow_soft_size = 0.06
    obj = bpy.data.objects.new(name, light)
    obj.location = head
    bpy.context.scene.collection.objects.link(obj)
    s = light.ldrm
    s.enabled = True  # Auto Size (the default) picks the map size from the tolerance and the camera
    s.seed = seed
    s.t_min, s.t_max = 1300.0, 2300.0
    s.jitter_amplitude = 0.025
    s.jitter_speed = 2.5
    f = light.ldrm_flame
    f.enabled = True
    f.seed = seed
    f.width, f.height = 64, 128
    f.world_height = 0.35
    f.offset = -(TORCH_LIGHT_ABOVE + FLAME_SINK)   # the flame's base on the handle's top
    f.couple_intensity = True
    return obj


def make_torch_corridor(path):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    render_settings(scene)
    stone = stone_material("Stone Wall", scale=1.6, bump=0.35)
    floor_mat = stone_material("Stone Floor", base=(0.25, 0.23, 0.21), scale=1.2, bump=0.5)
    wood = plain_material("Wood", (0.12, 0.06, 0.03), 0.8)
    iron = plain_material("Iron", (0.05, 0.05, 0.05), 0.5, 1.0)
    crate = plain_material("Crate Wood", (0.35, 0.22, 0.12), 0.8)
    length, width, height = 12.0, 3.0, 3.2
    box("Floor", (width, length, 0.2), (0, 0, -0.1), floor_mat)
    box("Ceiling", (width, length, 0.2), (0, 0, height + 0.1), stone)
    box("Wall Left", (0.3, length, height), (-width / 2 - 0.15, 0, height / 2), stone)
    box("Wall Right", (0.3, length, height), (width / 2 + 0.15, 0, height / 2), stone)
    box("Wall End", (width, 0.3, height), (0, length / 2 + 0.15, height / 2), stone)
    for i, yy in enumerate((-3.0, 0.5, 4.0)):
        for side in (-1, 1):
            box(f"Pillar {i} {'L' if side < 0 else 'R'}", (0.35, 0.35, height), (side * (width / 2 - 0.17), yy,
                                                                                 height / 2), stone)
    box("Crate", (0.6, 0.6, 0.6), (0.6, 1.6, 0.3), crate, rotation=(0, 0, 0.3))
    box("Crate Small", (0.4, 0.4, 0.4), (0.85, 2.3, 0.2), crate, rotation=(0, 0, -0.2))
    cylinder("Barrel", 0.3, 0.8, (-0.8, 2.6, 0.4), crate)
    torch("Torch", (-width / 2 + 0.08, -1.2, 1.7), (1.0, 0.0), wood, iron, seed=1)
    torch("Torch Far", (width / 2 - 0.08, 2.4, 1.7), (-1.0, 0.0), wood, iron, energy=110.0, seed=2)
    cam = bpy.data.cameras.new("Camera")
    cam.lens = 20.0
    cam_obj = bpy.data.objects.new("Camera", cam)
    cam_obj.location = (0.0, -5.6, 1.5)
    cam_obj.rotation_euler = (math.radians(86), 0, math.radians(-3))
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    bpy.context.view_layer.objects.active = scene.objects["Torch"]
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)
    bake_bounce_probe(path, (-width / 2, -length / 2, 0.0), (width / 2, length / 2, height))
    print(f"wrote {path}")


def _presets():
    import importlib

    from blender_env import MODULE

    return importlib.import_module(MODULE + ".operators.presets")


def preset_light(name, location, preset, seed=0, energy=None, flame=True):
    """A point light with an ldrm preset applied (LDRM on; flame fan on or off)."""
    light = bpy.data.lights.new(name, "POINT")
    obj = bpy.data.objects.new(name, light)
    obj.location = location
    bpy.context.scene.collection.objects.link(obj)
    _presets().apply_preset(obj, bpy.context.scene, preset)
    light.ldrm.seed = seed
    light.ldrm_flame.seed = seed
    light.ldrm_flame.enabled = flame
    if energy is not None:
        light.energy = energy
    return obj


def camera(scene, location, rotation_deg, lens):
    cam = bpy.data.cameras.new("Camera")
    cam.lens = lens
    obj = bpy.data.objects.new("Camera", cam)
    obj.location = location
    obj.rotation_euler = tuple(math.radians(a) for a in rotation_deg)
    scene.collection.objects.link(obj)
    scene.camera = obj
    return obj


def make_candle_table(path):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    render_settings(scene)
    scene.view_settings.exposure = 1.0  # a candle is a small light
    plaster = stone_material("Plaster", base=(0.55, 0.5, 0.44), scale=0.8, bump=0.15)
    floor_mat = stone_material("Floor Boards", base=(0.22, 0.14, 0.08), scale=0.9, bump=0.2)
    wood = plain_material("Table Wood", (0.28, 0.15, 0.07), 0.6)
    wax = plain_material("Wax", (0.85, 0.8, 0.7), 0.5)
    brass = plain_material("Brass", (0.8, 0.55, 0.25), 0.35, 1.0)
    glass = plain_material("Bottle", (0.05, 0.2, 0.08), 0.15)
    paper = plain_material("Book", (0.45, 0.08, 0.06), 0.8)
    w, d, h = 4.0, 4.0, 2.8
    box("Floor", (w, d, 0.1), (0, 0, -0.05), floor_mat)
    box("Ceiling", (w, d, 0.1), (0, 0, h + 0.05), plaster)
    box("Wall Back", (w, 0.2, h), (0, d / 2 + 0.1, h / 2), plaster)
    box("Wall Left", (0.2, d, h), (-w / 2 - 0.1, 0, h / 2), plaster)
    box("Wall Right", (0.2, d, h), (w / 2 + 0.1, 0, h / 2), plaster)
    box("Wall Front", (w, 0.2, h), (0, -d / 2 - 0.1, h / 2), plaster)
    top = 0.75
    box("Table Top", (1.2, 0.8, 0.05), (0, 0.6, top - 0.025), wood)
    for i, (x, y) in enumerate(((-0.55, 0.25), (0.55, 0.25), (-0.55, 0.95), (0.55, 0.95))):
        box(f"Table Leg {i}", (0.06, 0.06, top - 0.05), (x, y, (top - 0.05) / 2), wood)
    cylinder("Candle Holder", 0.05, 0.02, (0, 0.6, top + 0.01), brass, vertices=32)
    cylinder("Candle Wax", 0.022, 0.16, (0, 0.6, top + 0.1), wax, vertices=24)
    wick = plain_material("Wick", (0.02, 0.015, 0.01), 0.9)
    wick_top = top + 0.18 + 0.012
    cylinder("Candle Wick", 0.0015, 0.012, (0, 0.6, wick_top - 0.006), wick, vertices=8)
    cylinder("Bottle", 0.04, 0.3, (0.3, 0.8, top + 0.15), glass, vertices=24)
    box("Book", (0.22, 0.3, 0.05), (-0.3, 0.5, top + 0.025), paper, rotation=(0, 0, 0.35))
    cylinder("Cup", 0.035, 0.08, (0.2, 0.35, top + 0.04), brass, vertices=24)
    candle = preset_light("Candle", (0, 0.6, wick_top + 0.015), "candle", seed=1)
    candle.data.ldrm_flame.offset = -0.015 - 0.002   # the flame's base on the wick's top
    camera(scene, (0.0, -1.1, 1.2), (72, 0, 0), 28.0)
    bpy.context.view_layer.objects.active = scene.objects["Candle"]
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)
    bake_bounce_probe(path, (-w / 2, -d / 2, 0.0), (w / 2, d / 2, h))
    print(f"wrote {path}")


LOG_CENTRE, LOG_RADIUS = 0.12, 0.05
LOG_TOP = LOG_CENTRE + LOG_RADIUS   # where the campfire's logs cross, on the fire's axis


def make_campfire(path):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    render_settings(scene)
    ground = stone_material("Ground", base=(0.16, 0.13, 0.09), scale=0.5, bump=0.3)
    rock = stone_material("Rock", base=(0.3, 0.29, 0.27), scale=3.0, bump=0.5)
    bark = plain_material("Bark", (0.1, 0.06, 0.035), 0.9)
    charred = plain_material("Charred Wood", (0.03, 0.025, 0.02), 0.9)
    canvas = plain_material("Tent Canvas", (0.45, 0.4, 0.28), 0.9)
    box("Ground", (30.0, 30.0, 0.2), (0, 0, -0.1), ground)
    for i in range(9):
        a = 2 * math.pi * i / 9
        bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=0.13,
                                              location=(0.55 * math.cos(a), 0.55 * math.sin(a), 0.06))
        st = bpy.context.active_object
        st.name = f"Stone {i}"
        st.scale = (1.2, 0.9, 0.7)
        st.data.materials.append(rock)
    for i in range(4):
        a = math.pi * i / 4
        log = cylinder(f"Log {i}", LOG_RADIUS, 0.8, (0, 0, LOG_CENTRE), charred, rotation=(0, math.radians(70), a),
                       vertices=12)
        log.rotation_mode = "XYZ"  # tilt about Y first, then turn about Z to face
        log.rotation_euler = (0, math.radians(70), a)
    for i, (x, y, r) in enumerate(((-2.5, 3.0, 0.2), (2.8, 3.8, 0.25), (4.5, 1.0, 0.18), (-4.0, 0.5, 0.22))):
        cylinder(f"Tree {i}", r, 6.0, (x, y, 3.0), bark, vertices=16)
    cylinder("Bench Log", 0.16, 1.8, (0.2, 1.6, 0.16), bark, rotation=(0, math.radians(90), 0.15), vertices=16)
    bpy.ops.mesh.primitive_cone_add(vertices=4, radius1=1.3, depth=1.5, location=(-2.2, 1.6, 0.75),
                                    rotation=(0, 0, math.radians(20)))
    tent = bpy.context.active_object
    tent.name = "Tent"
    tent.data.materials.append(canvas)
    # Three lights in one fire, sharing its power and one bake (Share Bake Of the first): each is turned
    # another way, so each throws another side of the same flicker, and each dances on its own; the first
    # carries the flame fan.
    places = ((0.0, 0.0, 0.4), (0.18, -0.1, 0.3), (-0.15, 0.12, 0.32))
    turns = ((0.0, 0.0, 0.0), (50.0, 0.0, 120.0), (-40.0, 30.0, 240.0))
    for i, ((x, y, z), turn) in enumerate(zip(places, turns)):
        fire = preset_light(f"Fire {i}", (x, y, z), "campfire", seed=10 + i, energy=320.0, flame=(i == 0))
        fire.rotation_euler = tuple(math.radians(a) for a in turn)
        if i == 0:
            fire.data.ldrm_flame.offset = LOG_TOP - z   # the flame's base where the logs cross
        else:
            fire.data.ldrm.share_bake = bpy.data.lights["Fire 0"]
    camera(scene, (0.3, -4.2, 1.5), (78, 0, 4), 24.0)
    bpy.context.view_layer.objects.active = scene.objects["Fire 0"]
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)
    bake_bounce_probe(path, (-5.0, -5.0, 0.0), (5.0, 5.0, 3.0), cell=0.45)  # the camp: fire, stones, tent, trees
    print(f"wrote {path}")


PROBE_CELL = 0.3      # m between a volume probe's samples
PROBE_MAX = 16        # samples along an axis at most (the bake's time goes with their number)
PROBE_FRAME = 12      # the frame whose light the probe keeps (the docs' frame)
# The probe's box reaches this far past the room's surfaces: its samples on a wall are invalid, and the room's
# edge would blend with them (the corridor in 5.2: EEVEE at 0.76 of Cycles' level, 0.84 padded).
PROBE_PAD = 0.2       # m


def bake_bounce_probe(path, lo, hi, cell=PROBE_CELL):
    """Add a volume probe over the box ``lo``..``hi`` (and ``PROBE_PAD`` past it) to the saved scene at ``path``
    and bake it as an artist would for EEVEE: in a copy whose LDRM lights are baked and set up for EEVEE at
    ``PROBE_FRAME``, so the probe keeps their colour and power. Only the probe comes back into the scene, which
    stays free of baked files."""
    from bl_ext.user_default.ldrm import compat

    tmp = tempfile.mkdtemp(prefix="ldrm-probe-")
    copy = os.path.join(tmp, os.path.basename(path))
    try:
        shutil.copyfile(path, copy)
        bpy.ops.wm.open_mainfile(filepath=copy)
        scene = bpy.context.scene
        scene.frame_start = scene.frame_end = PROBE_FRAME
        assert bpy.ops.ldrm.bake(all_lights=True) == {"FINISHED"}
        assert bpy.ops.ldrm.eevee_enable(all_lights=True) == {"FINISHED"}
        scene.render.engine = compat.EEVEE
        scene.frame_set(PROBE_FRAME)
        size = [b - a for a, b in zip(lo, hi)]
        bpy.ops.object.lightprobe_add(type="VOLUME", location=tuple((a + b) / 2 for a, b in zip(lo, hi)))
        probe = bpy.context.active_object
        probe.name = probe.data.name = "Bounce Light"
        probe.scale = tuple(d / 2 + PROBE_PAD for d in size)
        probe.data.resolution_x, probe.data.resolution_y, probe.data.resolution_z = (
            max(4, min(PROBE_MAX, math.ceil(d / cell))) for d in size)
        probe.data.capture_emission = False  # the flame sprites' glow is their own, not bounce light
        with bpy.context.temp_override(object=probe, active_object=probe, selected_objects=[probe]):
            assert bpy.ops.object.lightprobe_cache_bake(subset="ACTIVE") == {"FINISHED"}
        bpy.ops.wm.save_mainfile()
        bpy.ops.wm.open_mainfile(filepath=path)
        with bpy.data.libraries.load(copy, link=False) as (src, dst):
            dst.objects = ["Bounce Light"]
        bpy.context.scene.collection.objects.link(dst.objects[0])
        bpy.ops.wm.save_mainfile(compress=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"baked the bounce light probe of {path}")


SAMPLES = {"torch_corridor.blend": make_torch_corridor, "candle_table.blend": make_candle_table,
           "campfire.blend": make_campfire}


if __name__ == "__main__":
    install_extension()
    names = sys.argv[1:] or list(SAMPLES)
    for name in names:
        SAMPLES[name](os.path.join(HERE, name))
