"""Cube-map atlas layout: which texel of which face looks in which light-local direction.

The LDRM is stored as a cube map around the light (paper, section 4 and Figure 4: "the arrows emitted from the
centre of the light through the box look up the radiance"). Faces follow the OpenGL / RenderMan convention
(major axis selects the face; ``s = sc / |ma|``, ``t = tc / |ma|`` with the OpenGL ``sc, tc`` table), and are
packed into one atlas image per frame:

    row 0:  +X  +Y  +Z
    row 1:  -X  -Y  -Z

Each face of ``size`` x ``size`` texels sits in a tile with a ``border`` of texels on every side. Border texels
hold the continuous function evaluated just beyond the face edge, so bilinear filtering at a face edge blends with
the right values and the seam disappears without any cross-face logic in the lookup.

Texel (px, py), counted from the image's top-left as OpenImageIO reads the file, of face F with
``rect = [x, y, w, h]`` looks along ``normalize(center + s * right + t * down)`` with
``s = 2 (px - x + 0.5) / w - 1`` and ``t = 2 (py - y + 0.5) / h - 1`` (the manifest's ``layout``).
Ties on the major axis (directions exactly on an edge or corner) go to X, then Y, then Z, as in the Blender node
group, so both sides pick the same face.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError
from . import validate

__all__ = ["FACE_NAMES", "FACE_BASIS", "CubeLayout", "face_of", "texel_solid_angles"]

FACE_NAMES = ("+X", "+Y", "+Z", "-X", "-Y", "-Z")

# (center, right, down) per face: direction = center + s*right + t*down, OpenGL cube-map convention.
FACE_BASIS: dict[str, tuple[tuple[int, int, int], tuple[int, int, int], tuple[int, int, int]]] = {
    "+X": ((1, 0, 0), (0, 0, -1), (0, -1, 0)),
    "-X": ((-1, 0, 0), (0, 0, 1), (0, -1, 0)),
    "+Y": ((0, 1, 0), (1, 0, 0), (0, 0, 1)),
    "-Y": ((0, -1, 0), (1, 0, 0), (0, 0, -1)),
    "+Z": ((0, 0, 1), (1, 0, 0), (0, -1, 0)),
    "-Z": ((0, 0, -1), (-1, 0, 0), (0, -1, 0)),
}
_BASIS = np.array([FACE_BASIS[f] for f in FACE_NAMES], dtype=np.float64)  # (6, 3 vectors, 3)

MAX_FACE_SIZE = 4096


def face_of(directions: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Face index (into ``FACE_NAMES``) and face coordinates ``s, t`` in [-1, 1] of each direction.

    Directions need not be normalised; the zero vector has no direction and raises :class:`ParameterError`.
    """
    d = np.asarray(directions, dtype=np.float64)
    if d.shape[-1:] != (3,):
        raise ParameterError(f"directions must have shape (..., 3), got {d.shape}")
    if not np.all(np.isfinite(d)):
        raise ParameterError("directions contain NaN or infinity; pass finite vectors")
    a = np.abs(d)
    m = a.max(axis=-1)
    if np.any(m == 0):
        raise ParameterError("the zero vector has no direction; pass non-zero direction vectors")
    axis = np.where(a[..., 0] >= m, 0, np.where(a[..., 1] >= m, 1, 2))
    major = np.take_along_axis(d, axis[..., None], axis=-1)[..., 0]
    face = axis + 3 * (major < 0)
    basis = _BASIS[face]
    s = np.einsum("...i,...i->...", d, basis[..., 1, :]) / m
    t = np.einsum("...i,...i->...", d, basis[..., 2, :]) / m
    return face, s, t


def _corner_area(x: NDArray, y: NDArray) -> NDArray:
    """Solid angle of the face region [0, x] x [0, y] on the plane at distance 1 (signed)."""
    return np.arctan2(x * y, np.sqrt(x * x + y * y + 1.0))


def texel_solid_angles(size: int) -> NDArray[np.float64]:
    """Exact solid angle (sr) of every texel of one ``size`` x ``size`` face; six faces sum to 4 pi."""
    edges = np.linspace(-1.0, 1.0, size + 1)
    F = _corner_area(edges[:, None], edges[None, :])
    return F[1:, 1:] - F[:-1, 1:] - F[1:, :-1] + F[:-1, :-1]


@dataclass(frozen=True)
class CubeLayout:
    """A 3 x 2 atlas of cube faces of ``size`` texels with ``border`` extra texels around each face."""

    size: int
    border: int = 1

    def __post_init__(self):
        validate.integer("size (cube face size in texels)", self.size, 1, MAX_FACE_SIZE)
        validate.integer("border (texels around each face)", self.border, 0, 8)
        if self.border > self.size:
            raise ParameterError(f"border ({self.border}) cannot exceed the face size ({self.size})")

    @property
    def tile(self) -> int:
        return self.size + 2 * self.border

    @property
    def width(self) -> int:
        return 3 * self.tile

    @property
    def height(self) -> int:
        return 2 * self.tile

    def rect(self, face: str | int) -> tuple[int, int, int, int]:
        """``[x, y, w, h]`` of the face proper (no border), from the atlas' top-left."""
        i = FACE_NAMES.index(face) if isinstance(face, str) else int(face)
        col, row = i % 3, i // 3
        return (col * self.tile + self.border, row * self.tile + self.border, self.size, self.size)

    def to_manifest(self) -> dict:
        """The manifest's ``layout`` entry."""
        faces = {}
        for name in FACE_NAMES:
            c, r, dn = FACE_BASIS[name]
            faces[name] = {"rect": list(self.rect(name)), "center": list(c), "right": list(r), "down": list(dn)}
        return {"width": self.width, "height": self.height, "face_size": self.size, "border": self.border,
                "faces": faces}

    @classmethod
    def from_manifest(cls, layout: dict) -> "CubeLayout":
        """Rebuild a layout from a manifest entry, checking that it is one this module can produce."""
        try:
            size = int(layout["faces"]["+X"]["rect"][2])
            border = int(layout["faces"]["+X"]["rect"][0])
        except (KeyError, TypeError, IndexError, ValueError) as exc:
            raise ParameterError(f"the manifest's layout is incomplete ({exc!r}); re-bake the map") from exc
        try:
            lay = cls(size, border)
        except ParameterError as exc:
            raise ParameterError(f"the manifest describes a cube layout other than ldrm's 3x2 atlas ({exc}); "
                                 f"re-bake the map or convert it to that layout") from exc
        if lay.to_manifest()["faces"] != layout["faces"] or (lay.width, lay.height) != (
                layout.get("width"), layout.get("height")):
            raise ParameterError("the manifest describes a cube layout other than ldrm's 3x2 atlas; "
                                 "re-bake the map or convert it to that layout")
        return lay

    @classmethod
    def from_image_size(cls, width: int, height: int, border: int = 1) -> "CubeLayout":
        """Infer the layout of an atlas image without a manifest: 3 x 2 tiles of ``size + 2 * border``."""
        if width * 2 != height * 3 or width % 3:
            raise ParameterError(f"an image of {width} x {height} is not a 3 x 2 cube atlas; it must be 3 tiles "
                                 f"wide and 2 high (e.g. {3 * 66} x {2 * 66} for 64-texel faces with a 1-texel "
                                 f"border)")
        return cls(width // 3 - 2 * border, border)

    # ----- texel <-> direction --------------------------------------------------------------------------
    @cached_property
    def _face_st(self) -> tuple[NDArray, NDArray, NDArray]:
        """Per atlas pixel: face index and face coordinates (s, t); border pixels get |s| or |t| > 1."""
        T, b, n = self.tile, self.border, self.size
        py, px = np.mgrid[0:self.height, 0:self.width]
        face = (px // T) + 3 * (py // T)
        s = 2.0 * ((px % T) - b + 0.5) / n - 1.0
        t = 2.0 * ((py % T) - b + 0.5) / n - 1.0
        return face, s, t

    def texel_directions(self) -> NDArray[np.float64]:
        """Unit light-local direction of every atlas pixel, shape (height, width, 3)."""
        face, s, t = self._face_st
        B = _BASIS[face]
        d = B[..., 0, :] + s[..., None] * B[..., 1, :] + t[..., None] * B[..., 2, :]
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def interior_mask(self) -> NDArray[np.bool_]:
        """True on the face texels proper, False on the borders."""
        _, s, t = self._face_st
        return (np.abs(s) < 1.0) & (np.abs(t) < 1.0)

    def solid_angle_weights(self) -> NDArray[np.float64]:
        """Solid angle of each atlas pixel, 0 on borders; the sum is 4 pi."""
        w = np.zeros((self.height, self.width))
        omega = texel_solid_angles(self.size)
        for i in range(6):
            x, y, sw, sh = self.rect(i)
            w[y:y + sh, x:x + sw] = omega
        return w

    def direction_to_pixel(self, directions: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
        """Continuous atlas pixel coordinates (px, py; texel centres at +0.5) and the face of each direction."""
        face, s, t = face_of(directions)
        col, row = face % 3, face // 3
        px = col * self.tile + self.border + (s + 1.0) * 0.5 * self.size
        py = row * self.tile + self.border + (t + 1.0) * 0.5 * self.size
        return px, py, face

    def direction_to_texel(self, directions: ArrayLike) -> tuple[NDArray, NDArray]:
        """Integer texel (px, py) of the face proper that contains each direction."""
        px, py, face = self.direction_to_pixel(directions)
        col, row = face % 3, face // 3
        x0 = col * self.tile + self.border
        y0 = row * self.tile + self.border
        ix = np.clip(np.floor(px).astype(np.int64), x0, x0 + self.size - 1)
        iy = np.clip(np.floor(py).astype(np.int64), y0, y0 + self.size - 1)
        return ix, iy

    def sample(self, atlas: NDArray, directions: ArrayLike, interpolation: str = "linear") -> NDArray:
        """Look ``directions`` up in ``atlas`` (height, width, C) the way the Blender node group does:
        face selection, then bilinear ('linear') or nearest ('closest') filtering of the atlas image."""
        px, py, _ = self.direction_to_pixel(directions)
        a = np.asarray(atlas)
        if interpolation == "closest":
            ix = np.clip(np.floor(px).astype(np.int64), 0, self.width - 1)
            iy = np.clip(np.floor(py).astype(np.int64), 0, self.height - 1)
            return a[iy, ix]
        if interpolation != "linear":
            raise ParameterError(f"interpolation must be 'linear' or 'closest', got {interpolation!r}")
        fx, fy = px - 0.5, py - 0.5
        x0, y0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
        ax, ay = (fx - x0)[..., None], (fy - y0)[..., None]
        x0c, x1c = np.clip(x0, 0, self.width - 1), np.clip(x0 + 1, 0, self.width - 1)
        y0c, y1c = np.clip(y0, 0, self.height - 1), np.clip(y0 + 1, 0, self.height - 1)
        top = a[y0c, x0c] * (1 - ax) + a[y0c, x1c] * ax
        bot = a[y1c, x0c] * (1 - ax) + a[y1c, x1c] * ax
        return top * (1 - ay) + bot * ay
