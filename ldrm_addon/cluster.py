"""A cluster of spot lights that approximates an LDRM frame: the LDRM for renderers without light node trees.

EEVEE ignores light node trees (docs/design.md#spot-cluster; tests/blender/test_eevee.py), so it cannot project
the radiance cube map. It does render spot lights with real shadows, and a spot of power P emits, toward a
direction at angle theta from its axis, exactly what a point light of power P emits times Blender's spot
attenuation (Cycles ``spot_light_attenuation`` in ``intern/cycles/kernel/light/spot.h``; EEVEE
``Light::shape_parameters_set``, ``spot_mul`` / ``spot_bias``; measured on renders to 0.01 % mean, 0.9 % max, in
both engines):

    a(theta) = smoothstep((cos theta - cos(size / 2)) / ((1 - cos(size / 2)) * blend))
    smoothstep(x) = 3 x^2 - 2 x^3 on [0, 1], 0 below, 1 above

So N spots at the light's centre, aimed along unit directions D_k, emit toward light-local direction d

    L_cluster(d) = sum_k  w_k * a(d . D_k)          (w_k: RGB power of spot k, in units of the point light's)

and the best cluster for one LDRM frame L(d) is the non-negative least-squares fit (solid-angle weighted, one RGB
channel at a time)

    min_{w >= 0}  sum_texels  Omega_i * (sum_k w_k a(d_i . D_k) - L(d_i))^2

Spots sit on a Fibonacci sphere (near-uniform spacing s = sqrt(4 pi / N)), with half-angle ``spread * s`` and
blend 1 (the bump a() then falls smoothly from the axis to the rim, and neighbouring cones overlap). The normal
matrix G = B^T Omega B depends only on the cluster and the atlas layout, so it is built once and each frame costs
one product B^T Omega L and a small N x N NNLS (Lawson and Hanson 1974, chapter 23, on the normal equations,
warm-started from the previous frame's active set).

The fit's fidelity is limited by the cluster's angular resolution, not by the map: see
:func:`fit_correlation` and ``docs/design.md#spot-cluster`` for measured correlations against noise frequency.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import validate
from .blackbody import LUMINANCE_REC709
from .cubemap import CubeLayout
from .errors import ParameterError

__all__ = ["spot_attenuation", "fibonacci_directions", "nnls_gram", "SpotCluster", "ClusterFit",
           "energy_and_colour", "weighted_correlation", "DEFAULT_COUNT", "DEFAULT_SPREAD"]

DEFAULT_COUNT = 128
# Half-angle / mean spacing. Measured on default LDRM frames (size 32, frames 1, 24, 48): sphere correlation of
# the fit 0.77 / 0.88 / 0.89 / 0.88 for 1.25 / 1.5 / 1.75 / 2.0 at N = 128 (blend 1.0 beats 0.5 and 0.75 at every
# spread); 1.6 is inside the flat optimum and keeps the cones narrow (cheaper shadow maps).
DEFAULT_SPREAD = 1.6
MAX_COUNT = 1024
# The spot angle is at most 180 degrees in Blender; the half-angle is kept just below 90 degrees.
_MAX_HALF = np.radians(89.9)
_GOLDEN_ANGLE = np.pi * (3.0 - np.sqrt(5.0))


def spot_attenuation(cos_theta: ArrayLike, spot_size: float, spot_blend: float) -> NDArray[np.float64]:
    """Blender's spot-cone attenuation for ``cos_theta`` (cosine of the angle to the spot axis).

    ``spot_size`` is the full cone angle in radians (Blender's *Spot Size*), ``spot_blend`` the *Blend* in [0, 1].
    At blend 0 the cone has a hard edge.

    Examples
    --------
    >>> float(spot_attenuation(1.0, np.radians(90), 1.0)), float(spot_attenuation(0.0, np.radians(90), 1.0))
    (1.0, 0.0)
    """
    validate.finite("spot_size (full cone angle, radians)", spot_size, 0.0, np.pi, lo_open=True)
    validate.finite("spot_blend", spot_blend, 0.0, 1.0)
    c = np.asarray(cos_theta, dtype=np.float64)
    ch = np.cos(0.5 * spot_size)
    # EEVEE clamps the blend width at 1e-8 (eevee_light.cc); a zero width is the hard cone.
    width = max((1.0 - ch) * spot_blend, 1e-8)
    x = np.clip((c - ch) / width, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def fibonacci_directions(n: int) -> NDArray[np.float64]:
    """``n`` unit vectors spread almost evenly over the sphere (Fibonacci lattice), shape (n, 3), deterministic."""
    validate.integer("number of directions", n, 1, 10 ** 7)
    i = np.arange(n, dtype=np.float64) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = _GOLDEN_ANGLE * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def nnls_gram(G: NDArray, h: NDArray, passive: NDArray | None = None, tol: float = 1e-10,
              max_iter: int | None = None) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Non-negative least squares on the normal equations: ``argmin_{x >= 0} x^T G x / 2 - h^T x``.

    Lawson-Hanson active-set method (Lawson and Hanson, *Solving Least Squares Problems*, 1974, Algorithm NNLS,
    chapter 23) with ``G = A^T A`` and ``h = A^T b`` given instead of ``A`` and ``b``. ``G`` must be symmetric
    positive definite. ``passive`` (bool, shape (n,)) warm-starts from a guess of the positive set, for example
    the previous frame's; the result is the same optimum, reached in fewer steps. Returns ``(x, passive set)``.

    Examples
    --------
    >>> x, _ = nnls_gram(np.eye(2), np.array([1.0, -1.0]))
    >>> x.tolist()
    [1.0, 0.0]
    """
    G = np.asarray(G, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    n = h.shape[0]
    if G.shape != (n, n):
        raise ParameterError(f"G must be ({n}, {n}) to match h, got {G.shape}")
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(h))):
        raise ParameterError("the fit has NaN or infinite values; check the map for non-finite pixels")
    scale = max(float(np.abs(h).max(initial=0.0)), 1e-300)
    eps = tol * scale
    P = np.zeros(n, dtype=bool) if passive is None else np.array(passive, dtype=bool)
    x = np.zeros(n)
    if P.any():
        # Warm start: solve on the guessed set and drop what is not positive until the rest is, which gives a
        # feasible start with P = {x > 0}, the invariant of the main loop.
        for _ in range(n):
            idx = np.flatnonzero(P)
            if not idx.size:
                break
            z = np.zeros(n)
            z[idx] = np.linalg.solve(G[np.ix_(idx, idx)], h[idx])
            bad = P & (z <= 0.0)
            if not bad.any():
                x = z
                break
            P &= ~bad
        else:
            P[:] = False
    max_iter = 3 * n + 10 if max_iter is None else max_iter
    for _ in range(max_iter):
        w = h - G @ x  # negative gradient
        cand = np.where(P, -np.inf, w)
        j = int(np.argmax(cand))
        if cand[j] <= eps:
            break
        P[j] = True
        x = _feasible(G, h, P, x)
        P &= x > 0
    return x, P


def _feasible(G: NDArray, h: NDArray, P: NDArray, x: NDArray) -> NDArray:
    """Inner loop of NNLS: solve on the passive set, stepping back to the boundary while a component is <= 0."""
    x = x.copy()
    for _ in range(P.size + 1):
        idx = np.flatnonzero(P)
        z = np.zeros_like(x)
        if idx.size:
            z[idx] = np.linalg.solve(G[np.ix_(idx, idx)], h[idx])
        bad = P & (z <= 0.0)
        if not bad.any():
            return z
        # step back to the first component that reaches 0 (x > 0 there; a component that joined at 0 with
        # z <= 0 stops the step at once)
        xb, denom = x[bad], x[bad] - z[bad]
        alpha = float(np.min(np.where(denom > 0.0, xb / np.where(denom > 0.0, denom, 1.0), 0.0)))
        x = x + alpha * (z - x)
        P &= x > 1e-15 * max(1.0, float(x.max(initial=0.0)))
        x[~P] = 0.0
    return x


def energy_and_colour(weights: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Split RGB spot powers (N, 3) into a power factor (N,) and a colour (N, 3) with max channel 1.

    This is how a Blender light (and a glTF / game-engine light) stores it: ``energy * colour``. A spot with no
    power gets colour white.
    """
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != 3:
        raise ParameterError(f"weights must have shape (N, 3), got {w.shape}")
    m = w.max(axis=1)
    safe = np.where(m > 0.0, m, 1.0)
    colour = np.where((m > 0.0)[:, None], w / safe[:, None], 1.0)
    return np.maximum(m, 0.0), np.clip(colour, 0.0, 1.0)


def weighted_correlation(a: ArrayLike, b: ArrayLike, weights: ArrayLike | None = None) -> float:
    """Pearson correlation of ``a`` and ``b`` with optional non-negative weights (e.g. solid angles)."""
    a = np.asarray(a, dtype=np.float64).ravel()
    b = np.asarray(b, dtype=np.float64).ravel()
    w = np.ones_like(a) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    if not (a.shape == b.shape == w.shape):
        raise ParameterError("correlation needs arrays of the same size")
    ws = w.sum()
    if ws <= 0:
        raise ParameterError("correlation needs some positive weight")
    da = a - np.sum(w * a) / ws
    db = b - np.sum(w * b) / ws
    den = np.sqrt(np.sum(w * da * da) * np.sum(w * db * db))
    if den == 0.0:
        raise ParameterError("correlation is undefined for a constant array")
    return float(np.sum(w * da * db) / den)


@dataclass(frozen=True)
class SpotCluster:
    """``count`` spots at one point, aimed along a Fibonacci sphere, with overlapping smooth cones.

    Directions are light-local (the same frame as the cube map: TexCoord > Normal in the Cycles light tree), and
    each spot emits along its own axis.
    """

    count: int = DEFAULT_COUNT
    spread: float = DEFAULT_SPREAD
    blend: float = 1.0

    def __post_init__(self):
        validate.integer("spot count", self.count, 1, MAX_COUNT)
        validate.finite("spread (cone half-angle / spot spacing)", self.spread, 0.0, 10.0, lo_open=True)
        validate.finite("blend", self.blend, 0.0, 1.0, lo_open=True)

    @property
    def spacing(self) -> float:
        """Mean angular spacing of the spots, radians (the side of the solid angle 4 pi / count)."""
        return float(np.sqrt(4.0 * np.pi / self.count))

    @property
    def half_angle(self) -> float:
        return float(min(_MAX_HALF, self.spread * self.spacing))

    @property
    def spot_size(self) -> float:
        """Blender's *Spot Size*: the full cone angle, radians."""
        return 2.0 * self.half_angle

    @cached_property
    def directions(self) -> NDArray[np.float64]:
        return fibonacci_directions(self.count)

    def basis(self, directions: ArrayLike) -> NDArray[np.float64]:
        """Attenuation of every spot toward every direction, shape (..., count)."""
        d = np.asarray(directions, dtype=np.float64)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        return spot_attenuation(d @ self.directions.T, self.spot_size, self.blend)

    def radiance(self, weights: ArrayLike, directions: ArrayLike) -> NDArray[np.float64]:
        """The cluster's RGB radiance (relative to the point light's) toward ``directions``, shape (..., 3)."""
        return self.basis(directions) @ np.asarray(weights, dtype=np.float64)

    def spots_reaching(self, directions: ArrayLike) -> NDArray[np.bool_]:
        """Which spots emit toward any of ``directions`` (light-local, shape (n, 3)), shape (count,).

        A spot whose cone holds no direction in which something is shadowed needs no shadow map: EEVEE's shadow
        maps take most of its render time (docs/design.md#spot-cluster), so such spots render shadowless at no
        loss (operators/eevee.py decides the directions by casting rays in the scene).

        Examples
        --------
        >>> c = SpotCluster(8)
        >>> bool(c.spots_reaching(c.directions[:1])[0]), int(c.spots_reaching(np.zeros((0, 3))).sum())
        (True, 0)
        """
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        if len(d) == 0:
            return np.zeros(self.count, dtype=bool)
        return (self.basis(d) > 0.0).any(axis=0)


class ClusterFit:
    """Fits a :class:`SpotCluster` to LDRM atlas frames of one :class:`CubeLayout`; reuse it for every frame.

    Examples
    --------
    >>> from .ldrm import LdrmGenerator
    >>> from .params import LdrmParams
    >>> gen = LdrmGenerator(LdrmParams(size=16))
    >>> fit = ClusterFit(SpotCluster(64), gen.layout)
    >>> w = fit.solve(gen.frame(1))
    >>> w.shape, bool((w >= 0).all())
    ((64, 3), True)
    """

    # Tikhonov term relative to the mean diagonal of G: keeps the normal equations well conditioned where cones
    # overlap much; 1e-6 moves the measured correlation by < 1e-3.
    RIDGE = 1e-6
    #: Fit texels per spot spacing: the map is area-averaged onto a cube of faces this many times finer than the
    #: spots' spacing (at least FIT_MIN_SIZE texels) before the fit; the cones are smooth at that scale, so finer
    #: texels only cost time and memory (a 1024-texel map would need a 6.5 GB basis at full resolution).
    FIT_TEXELS_PER_SPACING = 6
    FIT_MIN_SIZE = 32

    def __init__(self, cluster: SpotCluster, layout: CubeLayout, fit_size: int | None = None):
        """``fit_size``: face size the fit works at (default: FIT_TEXELS_PER_SPACING texels per spot spacing,
        at least FIT_MIN_SIZE; never more than the map's own)."""
        self.cluster, self.layout = cluster, layout
        w = layout.solid_angle_weights()
        self._mask = w > 0
        self._omega_fine = w[self._mask]
        if fit_size is None:
            need = int(math.ceil(self.FIT_TEXELS_PER_SPACING * (math.pi / 2) / cluster.spacing))
            fit_size = max(self.FIT_MIN_SIZE, need)
        self.fit_size = min(layout.size, validate.integer("fit size", fit_size, 1, 4096))
        if self.fit_size < layout.size:
            # Area-weighted box filter onto a coarse cube: each map texel adds its solid angle to the coarse
            # texel that holds its centre direction.
            coarse = CubeLayout(self.fit_size, 0)
            ix, iy = coarse.direction_to_texel(layout.texel_directions()[self._mask])
            n = coarse.width * coarse.height
            self._bin = iy * coarse.width + ix
            omega = np.bincount(self._bin, weights=self._omega_fine, minlength=n)
            used = omega > 0
            remap = np.cumsum(used) - 1                       # coarse texel -> row of the fit
            self._bin = remap[self._bin]
            self._omega = omega[used]
            dirs = coarse.texel_directions().reshape(-1, 3)[used]
        else:
            self._bin = None
            self._omega = self._omega_fine
            dirs = layout.texel_directions()[self._mask]
        self._B = cluster.basis(dirs)  # (fit texels, N)
        G = self._B.T @ (self._B * self._omega[:, None])
        G += self.RIDGE * np.trace(G) / cluster.count * np.eye(cluster.count)
        self._G = G
        self._passive = [None, None, None]
        self._B_fine = None

    def _target(self, atlas: ArrayLike) -> NDArray[np.float64]:
        """The map's interior texels (texels, 3), float64, non-negative."""
        a = np.asarray(atlas)
        if a.shape[:2] != (self.layout.height, self.layout.width) or a.ndim != 3 or a.shape[2] < 3:
            raise ParameterError(f"the map is {a.shape[1] if a.ndim > 1 else '?'} x {a.shape[0]} with shape "
                                 f"{a.shape}; this fit expects a {self.layout.width} x {self.layout.height} RGB "
                                 f"atlas of {self.layout.size}-texel faces")
        t = a[..., :3][self._mask].astype(np.float64)
        if not np.all(np.isfinite(t)):
            raise ParameterError("the map has NaN or infinite pixels; re-bake it")
        return np.maximum(t, 0.0)

    def _weighted_target(self, atlas: ArrayLike) -> NDArray[np.float64]:
        """Solid angle x radiance per fit texel (fit texels, 3): the map integrated over each fit texel."""
        t = self._target(atlas)
        if self._bin is None:
            return self._omega[:, None] * t
        wt = self._omega_fine[:, None] * t
        return np.stack([np.bincount(self._bin, weights=wt[:, c], minlength=len(self._omega))
                         for c in range(3)], axis=1)

    def solve(self, atlas: ArrayLike) -> NDArray[np.float64]:
        """Non-negative RGB powers (count, 3) of the spots, in units of the point light's power, for one atlas
        frame (height, width, 3). Consecutive calls warm-start from the previous frame."""
        H = self._B.T @ self._weighted_target(atlas)
        out = np.zeros((self.cluster.count, 3))
        for c in range(3):
            out[:, c], self._passive[c] = nnls_gram(self._G, H[:, c], self._passive[c])
        return out

    def fitted(self, weights: ArrayLike) -> NDArray[np.float64]:
        """The cluster's radiance at every interior texel of the map (texels, 3), in :meth:`solve`'s units (a
        diagnostic: at the map's full resolution, whatever resolution the fit works at)."""
        if self._bin is None:
            return self._B @ np.asarray(weights, dtype=np.float64)
        if self._B_fine is None:
            self._B_fine = self.cluster.basis(self.layout.texel_directions()[self._mask])
        return self._B_fine @ np.asarray(weights, dtype=np.float64)

    def correlation(self, atlas: ArrayLike, weights: ArrayLike) -> float:
        """Solid-angle-weighted correlation of the luminance of the fit and of the map over the sphere."""
        t = self._target(atlas)
        return weighted_correlation(t @ LUMINANCE_REC709, self.fitted(weights) @ LUMINANCE_REC709,
                                    self._omega_fine)

    def mean_ratio(self, atlas: ArrayLike, weights: ArrayLike) -> float:
        """Mean luminance of the fit over that of the map (energy kept by the fit; 1 is exact)."""
        t = self._target(atlas) @ LUMINANCE_REC709
        f = self.fitted(weights) @ LUMINANCE_REC709
        return float(np.sum(self._omega_fine * f) / np.sum(self._omega_fine * t))


def fit_correlation(params, cluster: SpotCluster, frames=(1, 24, 48)) -> tuple[float, float]:
    """(mean, min) sphere correlation between LDRM frames of ``params`` and their cluster fits."""
    from .ldrm import LdrmGenerator

    gen = LdrmGenerator(params)
    fit = ClusterFit(cluster, gen.layout)
    cs = []
    for f in frames:
        a = gen.frame(f)
        cs.append(fit.correlation(a, fit.solve(a)))
    return float(np.mean(cs)), float(np.min(cs))
