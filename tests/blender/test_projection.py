"""The light's node tree projects the cube atlas exactly as the engine addresses it (Cycles renders).

Most tests look from a point light at the origin through an equirectangular camera at the same point onto an
inward white sphere: every pixel then sees the sphere at the same distance and square-on to the light, so a
pixel's colour is the light's radiance toward that pixel's direction times one constant, and the ratio of the
render with LDRM on to the render with it off is the map's value in that direction.
"""

import math

import bpy
import numpy as np
import pytest

import blender_helpers as bh

W, H = 128, 64                 # panorama: 2.8 degrees a pixel
# A pixel filter this narrow puts every sample at the pixel centre, so a pixel shows the direction that
# equirect_directions() gives it instead of an average over its footprint (which mixes faces at an edge).
SHARP_FILTER = 0.01
FACE_HIT_MIN = 0.99            # goal: >= 99 % of pixels on the predicted face (99.97 % measured with a direction-coded atlas)
FACE_HIT_AWAY_MIN = 0.999      # beyond EDGE_MARGIN_DEG from an edge, the face choice is not in doubt at all
EDGE_MARGIN_DEG = 3.0
ROLL_SAME_MIN = 0.97           # goal: >= 97 % of pixels classify the same after a 90-degree turn
FRAME_DIFF_MIN = 0.02          # goal: frames 1 and 10 differ by > 2 % mean abs relative difference ...
FRAME_DIFF_NOISE_FACTOR = 5.0  # ... and by 5 x more than two renders of one frame with other sampling seeds
SAME_RENDER_MAX = 1e-4         # same frame, same seed: Cycles on the CPU repeats itself
ROOM_RATIO_TOL = 0.05          # goal: a closed room is as bright with LDRM on as off, within 5 %
# Render / engine sample, largest channel error relative to the pixel's luminance. Direct light from a point
# light is noise-free and the sharp filter samples each pixel's centre direction, so what is left is float
# rounding (measured: mean 5e-5, 99th percentile 7e-4); the smoke script, with Blender's default 1.5 px filter, saw 0.4 %.
PROJ_MEAN_ERR_MAX = 1e-3
PROJ_P99_ERR_MAX = 5e-3


@pytest.fixture
def coded(ldrm, tmp_path):
    """A direction-coded 16-texel atlas written as EXR (no manifest: the layout is inferred from the size)."""
    from ldrm_addon.cubemap import CubeLayout
    from ldrm_addon.imageio import write_image

    layout = CubeLayout(16, 1)
    path = tmp_path / "coded.exr"
    write_image(path, bh.coded_atlas(layout))
    return path


def _edge_margin_deg(d):
    """Angle (degrees) from each unit direction to the nearest cube edge plane |d_a| = |d_b|."""
    a = np.abs(d)
    major = a.max(axis=-1, keepdims=True)
    gaps = np.where(a >= major, np.inf, major - a)  # the major axis itself is no edge
    return np.degrees(np.arcsin(np.clip(gaps.min(axis=-1) / math.sqrt(2.0), 0.0, 1.0)))


def _coded_pano(coded, tmp_path):
    """The coded atlas on a lamp at the origin; returns the lamp, the render with LDRM off, and the map's value
    per pixel (on / off)."""
    scene, light = bh.pano_sphere_scene(res=(W, H), samples=4)
    scene.cycles.filter_width = SHARP_FILTER
    assert bpy.ops.ldrm.attach(filepath=str(coded), mode="SINGLE") == {"FINISHED"}
    on = bh.render(tmp_path / "on.exr")
    off = bh.render_plain(tmp_path / "off.exr", light)
    return light, off, on / off


def test_each_face_lands_where_the_layout_says(coded, tmp_path):
    from ldrm_addon.cubemap import FACE_NAMES, face_of

    _, _, value = _coded_pano(coded, tmp_path)
    d = bh.equirect_directions(W, H)
    want, _, _ = face_of(d)
    got = bh.classify(value)
    hit = float(np.mean(got == want))
    away = _edge_margin_deg(d) > EDGE_MARGIN_DEG
    hit_away = float(np.mean(got[away] == want[away]))
    per_face = {FACE_NAMES[f]: round(float(np.mean(got[want == f] == f)), 4) for f in range(6)}
    print(f"face landing: {hit:.4%} of all pixels, {hit_away:.4%} beyond {EDGE_MARGIN_DEG} deg of an edge")
    assert hit >= FACE_HIT_MIN, f"only {hit:.4%} of pixels on the predicted face; per face {per_face}"
    assert hit_away >= FACE_HIT_AWAY_MIN, (f"{hit_away:.4%} of pixels more than {EDGE_MARGIN_DEG} deg from an "
                                           f"edge on the predicted face; per face {per_face}")


def test_rotating_the_lamp_rotates_the_pattern(coded, tmp_path):
    from ldrm_addon.cubemap import face_of

    light, off, before = _coded_pano(coded, tmp_path)
    light.rotation_euler = (0.0, 0.0, math.pi / 2)
    after = bh.render(tmp_path / "after.exr") / off  # the lamp without LDRM is uniform: any turn has one "off"
    a, b = bh.classify(before), bh.classify(after)
    # Turning the lamp +90 degrees about Z moves its pattern +90 degrees in longitude; longitude falls to the
    # right in this panorama, so the picture moves a quarter width to the left.
    same = float(np.mean(b == np.roll(a, -W // 4, axis=1)))
    assert same >= ROLL_SAME_MIN, f"only {same:.4%} of pixels match the first render turned by 90 degrees"
    # ... and it is the turn the object's matrix gives: light-local direction = R^T world direction.
    R = bh.rotation_matrix((0.0, 0.0, math.pi / 2))
    want, _, _ = face_of(bh.equirect_directions(W, H) @ R)
    hit = float(np.mean(b == want))
    print(f"turned lamp: {same:.4%} match the rolled first render, {hit:.4%} on the R^T d face")
    assert hit >= FACE_HIT_MIN, f"turned lamp: only {hit:.4%} of pixels on the face R^T d predicts"


def test_frames_differ_more_than_sampling_noise(ldrm, tmp_path):
    scene, light = bh.box_room_scene(res=(64, 64), samples=16, bounces=0)
    scene.frame_start, scene.frame_end = 1, 10
    bh.save_blend(tmp_path / "room.blend")
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    f1 = bh.render(tmp_path / "f1.exr", 1)
    f1_again = bh.render(tmp_path / "f1_again.exr", 1)
    f10 = bh.render(tmp_path / "f10.exr", 10)
    scene.cycles.seed = 1
    f1_other_seed = bh.render(tmp_path / "f1_seed1.exr", 1)
    frames = bh.rel_diff(f1, f10)
    noise = bh.rel_diff(f1, f1_other_seed)
    repeat = bh.rel_diff(f1, f1_again)
    print(f"frame 1 vs 10: {frames:.3%}; other seed: {noise:.3%}; same seed: {repeat:.2e}")
    assert repeat <= SAME_RENDER_MAX, f"two renders of frame 1 with one seed differ by {repeat:.3e}"
    assert frames > FRAME_DIFF_MIN, f"frames 1 and 10 differ by only {frames:.3%}"
    assert frames > FRAME_DIFF_NOISE_FACTOR * noise, (f"frames 1 and 10 differ by {frames:.3%}, sampling noise "
                                                      f"alone by {noise:.3%}")


def test_closed_room_keeps_its_brightness(ldrm, tmp_path):
    # Energy preservation: each frame's solid-angle mean is the lamp's power, so with light bouncing around a
    # closed room the room's overall brightness does not change when LDRM is switched on.
    scene, light = bh.box_room_scene(res=(64, 64), samples=16, bounces=4)
    scene.frame_start = scene.frame_end = 1
    bh.save_blend(tmp_path / "room.blend")
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    on = bh.render(tmp_path / "on.exr", 1)
    off = bh.render_plain(tmp_path / "off.exr", light, 1)
    ratio = float(bh.luminance(on).mean() / bh.luminance(off).mean())
    print(f"closed room, 4 bounces: mean luminance on / off = {ratio:.4f}")
    assert abs(ratio - 1.0) <= ROOM_RATIO_TOL, f"mean luminance on / off = {ratio:.4f}"


def test_projection_follows_the_engine(ldrm, tmp_path):
    from ldrm_addon.cubemap import CubeLayout
    from ldrm_addon.imageio import read_image

    rotation = (0.3, -0.5, 1.1)  # an arbitrary turn: the lookup must be in the lamp's own axes
    scene, light = bh.pano_sphere_scene(res=(W, H), samples=16)
    scene.cycles.filter_width = SHARP_FILTER
    light.rotation_euler = rotation
    light.data.ldrm.size = 16
    scene.frame_start = scene.frame_end = 1
    bh.save_blend(tmp_path / "pano.blend")
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    on = bh.render(tmp_path / "on.exr", 1)
    off = bh.render_plain(tmp_path / "off.exr", light, 1)
    atlas = read_image(tmp_path / "ldrm" / light.data.name / "ldrm_0001.exr")[..., :3]
    d_local = bh.equirect_directions(W, H) @ bh.rotation_matrix(rotation)
    want = CubeLayout(16, 1).sample(atlas, d_local)
    got = on / off
    err = np.abs(got - want).max(axis=-1) / bh.luminance(want)
    mean, p99 = float(err.mean()), float(np.percentile(err, 99))
    print(f"projection vs engine: mean {mean:.2e}, p99 {p99:.2e}, max {float(err.max()):.2e}")
    assert mean <= PROJ_MEAN_ERR_MAX and p99 <= PROJ_P99_ERR_MAX, (
        f"render / engine: mean relative error {mean:.4%}, 99th percentile {p99:.4%}")


# The UV group evaluated node by node in float32 (the group as built in Blender, read back from its nodes and
# links) against the engine's direction_to_pixel; measured 1.5e-7 at most (4e-4 of a texel on a 1024 face).
GROUP_UV_TOL = 3e-7

_MATH = {
    "ABSOLUTE": lambda a, b, c: np.abs(a),
    "MAXIMUM": lambda a, b, c: np.maximum(a, b),
    "LESS_THAN": lambda a, b, c: (a < b).astype(np.float32),
    "GREATER_THAN": lambda a, b, c: (a > b).astype(np.float32),
    "ADD": lambda a, b, c: a + b,
    "SUBTRACT": lambda a, b, c: a - b,
    "MULTIPLY": lambda a, b, c: a * b,
    "DIVIDE": lambda a, b, c: np.divide(a, b, out=np.zeros_like(a * b), where=b != 0),  # Cycles' safe divide
    "MULTIPLY_ADD": lambda a, b, c: a * b + c,
    "SIGN": lambda a, b, c: np.sign(a),
}


def _evaluate_group(tree, inputs):
    """Output sockets of ``tree`` (name -> float32 array), computed from its nodes and links in float32.
    Only the node types the UV group uses; anything else fails the test with its name."""
    links = {(lk.to_node.name, lk.to_socket.identifier): lk.from_socket for lk in tree.links}
    memo = {}

    def socket_value(sock):
        key = (sock.node.name, sock.identifier)
        if key not in memo:
            memo[key] = node_output(sock.node, sock)
        return memo[key]

    def input_value(node, sock):
        src = links.get((node.name, sock.identifier))
        if src is not None:
            return socket_value(src)
        v = sock.default_value
        return np.float32(v) if isinstance(v, float) else np.asarray(v, dtype=np.float32)

    def node_output(node, out):
        kind = node.bl_idname
        ins = {s.identifier: s for s in node.inputs}
        if kind == "NodeGroupInput":
            return inputs[out.name]
        if kind == "ShaderNodeSeparateXYZ":
            v = input_value(node, node.inputs[0])
            return v[..., "XYZ".index(out.name)]
        if kind == "ShaderNodeSeparateColor":
            assert node.mode == "RGB"
            v = input_value(node, node.inputs[0])
            return v[..., ("Red", "Green", "Blue").index(out.name)]
        if kind in ("ShaderNodeCombineXYZ", "ShaderNodeCombineColor"):
            assert kind == "ShaderNodeCombineXYZ" or node.mode == "RGB"
            parts = [np.broadcast_to(input_value(node, s), inputs["Direction"].shape[:-1]) for s in node.inputs]
            return np.stack(parts, axis=-1).astype(np.float32)
        if kind == "ShaderNodeMath":
            assert not node.use_clamp
            a, b, c = (input_value(node, s) for s in node.inputs[:3])
            return np.asarray(_MATH[node.operation](a, b, c), dtype=np.float32)
        if kind == "ShaderNodeMix":
            assert node.data_type == "FLOAT" and not node.clamp_factor
            t = input_value(node, ins["Factor_Float"])
            a, b = input_value(node, ins["A_Float"]), input_value(node, ins["B_Float"])
            return np.asarray(a * (np.float32(1) - t) + b * t, dtype=np.float32)
        if kind == "ShaderNodeMapRange":  # Cycles' svm_node_map_range, linear
            assert node.data_type == "FLOAT" and node.interpolation_type == "LINEAR" and not node.clamp
            v, f0, f1, t0, t1 = (input_value(node, ins[k]) for k in ("Value", "From Min", "From Max", "To Min",
                                                                    "To Max"))
            span = np.broadcast_to(f1 - f0, np.broadcast(v, f1).shape)
            factor = np.divide(v - f0, span, out=np.zeros(span.shape, np.float32), where=span != 0)
            return np.where(span != 0, t0 + factor * (t1 - t0), np.float32(0)).astype(np.float32)
        raise AssertionError(f"the UV group has a {kind} node this test cannot evaluate")

    out = next(n for n in tree.nodes if n.bl_idname == "NodeGroupOutput")
    return {s.name: input_value(out, s) for s in out.inputs if s.name}


@pytest.mark.parametrize("size,border", [(64, 1), (17, 2), (1024, 0)])
def test_the_uv_group_addresses_the_atlas_as_the_engine_does(ldrm, size, border):
    """Every direction, including exact edge and corner ties (which a render cannot aim at), gets the engine's
    face and atlas position from the group as built; fails if one node is miswired or one sign is off."""
    from ldrm_addon.cubemap import CubeLayout

    tree = ldrm.node_groups.projection.ensure_uv_group()
    rng = np.random.default_rng(7)
    ties = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) if a or b or c]
    ties += [(1, 1, 0.3), (0.3, 1, 1), (1, 0.3, 1), (-1, 1, 0.2), (0.2, -1, -1), (-0.5, 0.5, -0.5)]
    d = np.concatenate([rng.normal(size=(20000, 3)), np.array(ties, float)]).astype(np.float32)
    got = _evaluate_group(tree, {"Direction": d, "Face Size": np.float32(size), "Border": np.float32(border)})

    layout = CubeLayout(size, border)
    px, py, face = layout.direction_to_pixel(d.astype(np.float64))
    uv = got["UV"]
    err_u = np.abs(uv[:, 0] - px / layout.width)
    err_v = np.abs(uv[:, 1] - (1.0 - py / layout.height))
    print(f"UV group vs engine ({size}, {border}): max |du| {err_u.max():.2e}, max |dv| {err_v.max():.2e}")
    assert err_u.max() < GROUP_UV_TOL and err_v.max() < GROUP_UV_TOL
    assert np.array_equal(got["Face"].astype(np.int64), face)
