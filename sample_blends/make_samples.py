"""Generate the sample scenes in this folder (run from the repository root, after scripts/bootstrap.sh):

    .venv/bin/python sample_blends/make_samples.py

- torch_corridor.blend: a torch-lit stone corridor with bump-mapped walls, like the paper's Figure 5.

The scenes reference no baked files; open one and press Bake LDRM (or run scripts/render_sample.py).
"""

import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
from blender_env import bpy, install_extension  # noqa: E402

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
    bpy.ops.object.shade_smooth()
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
    scene.view_settings.view_transform = "AgX"
    scene.view_settings.exposure = 0.0
    scene.world = bpy.data.worlds.new("Night")
    scene.world.color = (0.0, 0.0, 0.0)
    if scene.world.node_tree:
        scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0


def torch(name, location, facing, wood, iron, energy=250.0, seed=0):
    """A wall torch: a tilted wooden handle in an iron bracket, and an LDRM point light at its head."""
    tilt = math.radians(25)
    yaw = math.atan2(facing[1], facing[0])
    x, y, z = location
    handle = cylinder(f"{name} Handle", 0.03, 0.45, (x, y, z), wood, rotation=(0, tilt, yaw))
    handle.rotation_mode = "ZYX"
    handle.rotation_euler = (0, tilt, yaw)
    cylinder(f"{name} Bracket", 0.045, 0.06, (x - 0.06 * facing[0], y - 0.06 * facing[1], z - 0.05), iron)
    head = (x + 0.1 * facing[0], y + 0.1 * facing[1], z + 0.28)
    light = bpy.data.lights.new(name, "POINT")
    light.energy = energy
    light.color = (1.0, 1.0, 1.0)
    light.shadow_soft_size = 0.06
    obj = bpy.data.objects.new(name, light)
    obj.location = head
    bpy.context.scene.collection.objects.link(obj)
    s = light.ldrm
    s.enabled = True
    s.size = 64
    s.seed = seed
    s.t_min, s.t_max = 1300.0, 2300.0
    s.jitter_amplitude = 0.025
    s.jitter_speed = 2.5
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
    torch("Torch", (-width / 2 + 0.08, 1.8, 1.7), (1.0, 0.0), wood, iron, seed=1)
    torch("Torch Far", (width / 2 - 0.08, 6.0 - 1.2, 1.7), (-1.0, 0.0), wood, iron, energy=200.0, seed=2)
    cam = bpy.data.cameras.new("Camera")
    cam.lens = 20.0
    cam_obj = bpy.data.objects.new("Camera", cam)
    cam_obj.location = (0.0, -5.6, 1.5)
    cam_obj.rotation_euler = (math.radians(86), 0, math.radians(-3))
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    bpy.context.view_layer.objects.active = scene.objects["Torch"]
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)
    print(f"wrote {path}")


if __name__ == "__main__":
    install_extension()
    make_torch_corridor(os.path.join(HERE, "torch_corridor.blend"))
