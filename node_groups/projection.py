"""The "LDRM Cubemap Projection" node groups: a light-local direction in, the baked cube map's colour out.

Blender has no cube-map lookup node, so the face selection and atlas addressing of ``ldrm_addon.cubemap`` are
rebuilt from math nodes in a shared group, "LDRM Cube Atlas UV" (direction, face size, border -> atlas UV). Each
baked map gets its own small "LDRM Cubemap Projection" group around it, holding the Image Texture that plays the
map's sequence. Both are get-or-create and stamped with a version: an older group found in a file is rebuilt in
place (users keep pointing at it), never duplicated.

Addressing (the manifest's convention, see ``ldrm_addon/cubemap.py``): the major axis picks the face (ties go to
X, then Y, then Z), s = dot(d, right) / |major|, t = dot(d, down) / |major|, and in atlas pixels
px = col * tile + border + (s + 1) / 2 * size, py = row * tile + border + (t + 1) / 2 * size, with col = axis and
row = 1 for negative faces. Blender's image V runs bottom-up, so V = 1 - py / height.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import bpy

from ..ldrm_addon import naming
from ..ldrm_addon.errors import ParameterError

N_MAP = "LDRM Map"  # the group's Image Texture node

UV_GROUP = "LDRM Cube Atlas UV"
PROJECTION_GROUP = "LDRM Cubemap Projection"
UV_VERSION = 4
PROJECTION_VERSION = 1
VERSION_KEY = "ldrm_version"


class _Builder:
    """Terse node creation for math-heavy groups."""

    def __init__(self, tree: bpy.types.NodeTree):
        self.tree = tree
        self.x = 0

    def _place(self, node):
        node.location = (self.x, -((len(self.tree.nodes) % 8) * 140))
        self.x += 60
        return node

    def _connect(self, sock, value):
        if isinstance(value, bpy.types.NodeSocket):
            self.tree.links.new(value, sock)
        elif value is not None:
            sock.default_value = value

    def math(self, op, a, b=None, c=None):
        n = self._place(self.tree.nodes.new("ShaderNodeMath"))
        n.operation = op
        for sock, v in zip(n.inputs, (a, b, c)):
            self._connect(sock, v)
        return n.outputs[0]

    def mix(self, a, b, factor):
        """Float Mix node, factor unclamped: exactly ``a`` at factor 0 and ``b`` at 1 (a select)."""
        n = self._place(self.tree.nodes.new("ShaderNodeMix"))
        n.data_type, n.clamp_factor = "FLOAT", False
        by_id = {sock.identifier: sock for sock in n.inputs}  # the names repeat for each data type
        self._connect(by_id["Factor_Float"], factor)
        self._connect(by_id["A_Float"], a)
        self._connect(by_id["B_Float"], b)
        return next(sock for sock in n.outputs if sock.identifier == "Result_Float")

    def map_range(self, value, from_min, from_max, to_min, to_max):
        """Float Map Range, linear, unclamped: to_min + (value - from_min) / (from_max - from_min) x (to_max -
        to_min), and 0 where from_max = from_min (Cycles' svm_node_map_range). One shader node doing a
        division and a multiply-add."""
        n = self._place(self.tree.nodes.new("ShaderNodeMapRange"))
        n.data_type, n.interpolation_type, n.clamp = "FLOAT", "LINEAR", False
        by_id = {sock.identifier: sock for sock in n.inputs}  # the vector copies share the names
        for ident, v in zip(("Value", "From Min", "From Max", "To Min", "To Max"),
                            (value, from_min, from_max, to_min, to_max)):
            self._connect(by_id[ident], v)
        return n.outputs["Result"]

    def separate_rgb(self, v):
        """Separate Color (RGB): the three components of a vector from one Cycles shader node (Separate XYZ
        compiles to one per component)."""
        n = self._place(self.tree.nodes.new("ShaderNodeSeparateColor"))
        n.mode = "RGB"
        self._connect(n.inputs[0], v)
        return n.outputs["Red"], n.outputs["Green"], n.outputs["Blue"]

    def combine_rgb(self, x, y, z):
        """Combine Color (RGB): one Cycles shader node for a vector from three floats (Combine XYZ takes three)."""
        n = self._place(self.tree.nodes.new("ShaderNodeCombineColor"))
        n.mode = "RGB"
        for sock, v in zip(n.inputs, (x, y, z)):
            self._connect(sock, v)
        return n.outputs[0]


def _version(tree) -> int:
    return int(tree.get(VERSION_KEY, 0)) if tree is not None else -1


# (name, in_out, socket type) of each group's interface, in order.
_UV_SOCKETS = (("Direction", "INPUT", "NodeSocketVector"), ("Face Size", "INPUT", "NodeSocketFloat"),
               ("Border", "INPUT", "NodeSocketFloat"), ("UV", "OUTPUT", "NodeSocketVector"),
               ("Face", "OUTPUT", "NodeSocketFloat"))
_PROJECTION_SOCKETS = (("Direction", "INPUT", "NodeSocketVector"), ("Color", "OUTPUT", "NodeSocketColor"))


def _reset(tree: bpy.types.NodeTree, sockets) -> None:
    """Clear the nodes; rebuild the interface only if it differs. Keeping matching sockets keeps their
    identifiers, so group nodes elsewhere keep their links and input values across an upgrade."""
    tree.nodes.clear()
    items = [i for i in tree.interface.items_tree if i.item_type == "SOCKET"]
    have = [(i.name, i.in_out, i.socket_type) for i in items]
    want = [tuple(s) for s in sockets]
    key = lambda s: (s[1], want.index(s) if s in want else -1)  # noqa: E731  (Blender lists outputs first)
    if sorted(have, key=key) == sorted(want, key=key):
        return
    tree.interface.clear()
    for name, in_out, stype in sockets:
        tree.interface.new_socket(name, in_out=in_out, socket_type=stype)


def _build_uv(tree: bpy.types.NodeTree) -> None:
    """The lookup in 22 nodes, each one Cycles shader node, of the cheapest kinds that do the job. Cycles'
    interpreter costs more per node than the arithmetic: in the cost room a float Mix costs 4.5 M instructions a
    render, a Math node 5.4 M (3.3 / 6.5 M in Blender 4.5), and Separate / Combine XYZ compile to one shader node
    per component where Separate / Combine Color (RGB) are one. So the picks, "Y", -z and both multiply-adds are Mix
    nodes, the divisors are picked straight from the components (no M and |M| first), one Map Range (a division and
    a multiply-add) gives v, and the components go in and out through the Color nodes; 13 of the 22 are Mix nodes.
    Checked in float32 against ``CubeLayout.direction_to_pixel`` at 200,000 random directions and every edge and
    corner tie for seven layouts: the same face everywhere, UV within 1.5e-7 (4e-4 of a texel on a 1024 face);
    tests/blender/test_projection.py evaluates the built group node by node and checks it in renders. The
    instruction counts: docs/design.md#cycles-instruction-counts; re-measure:
    benchmarks/bench_cycles_instructions.py --by-function. A change of the nodes bumps ``UV_VERSION``."""
    _reset(tree, _UV_SOCKETS)
    iface = {i.name: i for i in tree.interface.items_tree if i.item_type == "SOCKET"}
    iface["Face Size"].default_value, iface["Face Size"].min_value = 64.0, 1.0
    iface["Border"].default_value, iface["Border"].min_value = 1.0, 0.0

    b = _Builder(tree)
    gin = tree.nodes.new("NodeGroupInput")
    gin.location = (-400, 0)
    gout = tree.nodes.new("NodeGroupOutput")
    d, n, br = gin.outputs["Direction"], gin.outputs["Face Size"], gin.outputs["Border"]

    # Face choice with the engine's tie order X > Y > Z: X unless |x| < max(|y|, |z|); then Z only if |y| < |z|.
    # The tests give 0 or 1, so "Y" (not X and not Z) is not_x (1 - z_over_y), one Mix; a Mix whose factor is 0
    # or 1 returns A or B exactly, so every select here is exact.
    dx, dy, dz = b.separate_rgb(d)
    ax, ay, az = b.math("ABSOLUTE", dx), b.math("ABSOLUTE", dy), b.math("ABSOLUTE", dz)
    z_over_y = b.math("LESS_THAN", ay, az)
    max_yz = b.mix(ay, az, z_over_y)                    # max(|y|, |z|)
    not_x = b.math("LESS_THAN", ax, max_yz)
    is_y = b.mix(not_x, 0.0, z_over_y)                  # not_x (1 - z_over_y)

    # Face coordinates (cubemap.FACE_BASIS divided by |M|, M the signed major component), with the signs moved
    # into M or |M|:  +-X: s = -z / M, t = -y / |M|;  +-Y: s = x / |M|, t = z / M;  +-Z: s = x / M, t = -y / |M|.
    # Each divisor is picked straight from the components (X, then Y or Z), not from M and |M|: one Mix fewer.
    div_s = b.mix(dx, b.mix(ay, dz, z_over_y), not_x)   # M, |y|, M
    div_t = b.mix(ax, b.mix(dy, az, z_over_y), not_x)   # |x|, M, |z|
    neg_z = b.mix(0.0, dz, -1.0)  # -z, the one negation, shared by s (X faces) and -t (Y faces)
    s = b.math("DIVIDE", b.mix(neg_z, dx, not_x), div_s)

    # Atlas UV: u = (col * tile + border + (s + 1) / 2 * size) / (3 tile), col = is_y + 2 is_z;
    # v = 1 - (row * tile + border + (t + 1) / 2 * size) / (2 tile), row = (1 - sign(M)) / 2.
    # Everything built from Face Size and Border alone folds to a constant in Cycles' shader compiler.
    tile = b.math("MULTIPLY_ADD", br, 2.0, n)
    half = b.math("MULTIPLY", n, 0.5)
    centre = b.math("ADD", br, half)
    ku = b.math("DIVIDE", half, b.math("MULTIPLY", tile, 3.0))
    kv = b.math("DIVIDE", half, b.math("MULTIPLY", tile, -2.0))
    cu = b.math("DIVIDE", centre, b.math("MULTIPLY", tile, 3.0))
    cv = b.math("SUBTRACT", 0.75, b.math("DIVIDE", centre, b.math("MULTIPLY", tile, 2.0)))
    # u = ku s + off, off the column's offset cu + col / 3 picked like the divisors (X, then Y or Z). As one Mix
    # with the constant factor ku: off' (1 - ku) + s ku, off' = off / (1 - ku) (a Mix costs less than a Multiply
    # Add; one rounding more, UV within 1.5e-7 of the engine's).
    one_ku = b.math("SUBTRACT", 1.0, ku)
    off = [b.math("DIVIDE", b.math("ADD", cu, k / 3.0), one_ku) for k in range(3)]
    u = b.mix(b.mix(off[0], b.mix(off[1], off[2], z_over_y), not_x), s, ku)
    # v = kv t + sign(M) / 4 + cv with -t = (y | -z) / div_t, and sign(M) = div_s / div_t on every face, so
    # v = -kv ((y | -z) + c div_s) / div_t + cv with c = 1 / (4 -kv): no Sign node. The numerator is one Mix with
    # the constant factor f = c / (1 + c): (1 - f) ((y | -z) + c div_s); the division, the 1 + c back and the
    # last multiply-add are one Map Range from [0, div_t] to [cv, cv - kv (1 + c)] (div_t = 0 only for d = 0).
    neg_kv = b.math("MULTIPLY", kv, -1.0)
    c_row = b.math("DIVIDE", 0.25, neg_kv)
    c1 = b.math("ADD", c_row, 1.0)
    num_t = b.mix(b.mix(dy, neg_z, is_y), div_s, b.math("DIVIDE", c_row, c1))
    v = b.map_range(num_t, 0.0, div_t, cv, b.math("MULTIPLY_ADD", neg_kv, c1, cv))
    gout.location = (b.x + 200, 0)
    tree.links.new(b.combine_rgb(u, v, 0.0), gout.inputs["UV"])
    # Face index (only evaluated where the output is used): row * 3 + col, col = not_x + is_z.
    major = b.mix(dx, b.mix(dy, dz, z_over_y), not_x)   # M
    row = b.math("LESS_THAN", major, 0.0)
    col = b.math("ADD", not_x, b.math("MULTIPLY", not_x, z_over_y))
    tree.links.new(b.math("MULTIPLY_ADD", row, 3.0, col), gout.inputs["Face"])
    tree[VERSION_KEY] = UV_VERSION


def ensure_uv_group() -> bpy.types.NodeTree:
    """Get or create (or upgrade) the shared direction -> atlas UV group."""
    tree = bpy.data.node_groups.get(UV_GROUP)
    if tree is not None and tree.bl_idname != "ShaderNodeTree":
        tree.name = UV_GROUP + " (not LDRM)"
        tree = None
    if tree is None:
        tree = bpy.data.node_groups.new(UV_GROUP, "ShaderNodeTree")
    if _version(tree) != UV_VERSION:
        _build_uv(tree)
        _relink_users(tree)
    return tree


def _relink_users(uv_tree: bpy.types.NodeTree) -> None:
    """After the UV group's interface changed, restore every projection group that uses it from the layout
    stored on that group (``configure_projection`` keeps it)."""
    for g in bpy.data.node_groups:
        node = g.nodes.get("Atlas UV") if g.bl_idname == "ShaderNodeTree" else None
        if node is None or node.bl_idname != "ShaderNodeGroup" or node.node_tree != uv_tree:
            continue
        if "Direction" in node.inputs and not node.inputs["Direction"].is_linked and "Group Input" in g.nodes:
            g.links.new(g.nodes["Group Input"].outputs["Direction"], node.inputs["Direction"])
        if "UV" in node.outputs and not node.outputs["UV"].is_linked and N_MAP in g.nodes:
            g.links.new(node.outputs["UV"], g.nodes[N_MAP].inputs["Vector"])
        for key, sock in (("ldrm_face_size", "Face Size"), ("ldrm_border", "Border")):
            if key in g and sock in node.inputs:
                node.inputs[sock].default_value = float(g[key])


def _build_projection(tree: bpy.types.NodeTree) -> None:
    _reset(tree, _PROJECTION_SOCKETS)
    gin = tree.nodes.new("NodeGroupInput")
    gin.name = "Group Input"
    gin.location = (-500, 0)
    uv = tree.nodes.new("ShaderNodeGroup")
    uv.name = uv.label = "Atlas UV"
    uv.location = (-300, 0)
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.name = tex.label = N_MAP
    tex.location = (-50, 0)
    tex.interpolation = "Linear"
    tex.extension = "EXTEND"
    gout = tree.nodes.new("NodeGroupOutput")
    gout.location = (250, 0)
    uv.node_tree = ensure_uv_group()
    tree.links.new(gin.outputs["Direction"], uv.inputs["Direction"])
    tree.links.new(uv.outputs["UV"], tex.inputs["Vector"])
    tree.links.new(tex.outputs["Color"], gout.inputs["Color"])
    tree[VERSION_KEY] = PROJECTION_VERSION


def ensure_projection_group(existing: bpy.types.NodeTree | None, label: str) -> bpy.types.NodeTree:
    """Get (``existing``, upgraded if old) or create the projection group of one baked map."""
    tree = existing
    if tree is None or tree.bl_idname != "ShaderNodeTree":
        tree = bpy.data.node_groups.new(f"{PROJECTION_GROUP} ({label})", "ShaderNodeTree")
    uv = tree.nodes.get("Atlas UV")
    if _version(tree) != PROJECTION_VERSION or uv is None or _version(uv.node_tree) != UV_VERSION:
        image = tree.nodes[N_MAP].image if N_MAP in tree.nodes else None
        _build_projection(tree)
        tree.nodes[N_MAP].image = image
    return tree


def configure_projection(tree: bpy.types.NodeTree, image: bpy.types.Image, face_size: int, border: int,
                         first: int, count: int, file_first: int, sequence: bool,
                         interpolation: str = "Linear") -> None:
    """Point the group at ``image`` with the given layout and frame mapping."""
    uv = tree.nodes["Atlas UV"]
    uv.inputs["Face Size"].default_value = float(face_size)
    uv.inputs["Border"].default_value = float(border)
    tree["ldrm_face_size"], tree["ldrm_border"] = int(face_size), int(border)
    tex = tree.nodes[N_MAP]
    tex.image = image
    tex.interpolation = interpolation
    iu = tex.image_user
    if sequence:
        # Scene frame f shows file (f - frame_start + 1) + frame_offset (measured: tests/blender/
        # test_operators.py::test_attach_a_command_line_sequence_plays_file_n_on_frame_n); hold the last frame
        # past the end rather than wrapping, so a longer scene does not jump back. read_projection() reads this.
        iu.frame_start = first
        iu.frame_duration = count
        iu.frame_offset = file_first - 1
        iu.use_cyclic = False
        iu.use_auto_refresh = True


@dataclass(frozen=True)
class ProjectionLayout:
    """What a configured projection group shows: the atlas layout and which file each scene frame plays. The one
    reader of what :func:`configure_projection` wrote (the EEVEE fit uses it, not node names)."""

    face_size: int
    border: int
    path: str                 # absolute path of the image (its first file for a sequence)
    sequence: bool
    frame_start: int = 1
    frame_duration: int = 1
    frame_offset: int = 0
    cyclic: bool = False

    def shown_files(self, scene_first: int, scene_last: int, current: int) -> list[tuple[int, str]]:
        """``(scene frame, file)`` for every frame whose file differs from a neighbour's, as the light tree plays
        them: a sequence over its own range (held before and after it), a cyclic one over the scene's range, a
        single image once (at ``current``)."""
        if not self.sequence:
            return [(current, self.path)]
        start, length, offset = self.frame_start, max(1, self.frame_duration), self.frame_offset
        if self.cyclic:
            frames = range(scene_first, scene_last + 1)
            numbers = [((f - start) % length) + 1 + offset for f in frames]
        else:
            frames = range(start, start + length)
            numbers = [f - start + 1 + offset for f in frames]
        return [(f, naming.sequence_file(self.path, n)) for f, n in zip(frames, numbers)]


def read_projection(tree: bpy.types.NodeTree | None) -> ProjectionLayout | None:
    """The layout :func:`configure_projection` gave ``tree``, or None if it has no map or no layout."""
    if tree is None or N_MAP not in tree.nodes or "ldrm_face_size" not in tree:
        return None
    tex = tree.nodes[N_MAP]
    img = tex.image
    if img is None:
        return None
    path = os.path.normpath(bpy.path.abspath(img.filepath, library=img.library))
    iu = tex.image_user
    if img.source != "SEQUENCE":
        return ProjectionLayout(int(tree["ldrm_face_size"]), int(tree["ldrm_border"]), path, False)
    if naming.split_numbered(os.path.basename(path)) is None:
        raise ParameterError(f"{os.path.basename(path)} has no frame number; re-bake or re-attach the map")
    return ProjectionLayout(int(tree["ldrm_face_size"]), int(tree["ldrm_border"]), path, True, iu.frame_start,
                            iu.frame_duration, iu.frame_offset, iu.use_cyclic)


classes = ()


def register():
    pass


def unregister():
    pass
