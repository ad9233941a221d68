"""Improved Perlin noise in 3D and 4D, vectorised with numpy, and its fractal sum (fBm).

The LDRM is Perlin noise of direction and time (paper, sections 4 and 5.2); the dancing-shadow offset is
Perlin noise of time (5.2). This module is the noise, nothing else.

References
----------
- K. Perlin, "Improving Noise", SIGGRAPH 2002: quintic fade 6t^5 - 15t^4 + 10t^3, a permutation hash and the
  12 cube-edge gradients (padded to 16). ``noise3`` is that algorithm with Perlin's own permutation and
  reproduces his reference value noise(3.14, 42, 7) = 0.136920.
- S. Gustavson, "Simplex noise demystified" (2005): the 32 gradients (0, +-1, +-1, +-1) and permutations used by
  4D gradient noise; ``noise4`` uses them with the same fade and hash.

Determinism: randomness comes only from ``seed``; the permutation is shuffled by a splitmix64-driven Fisher-Yates
written here in integer arithmetic, so the same seed gives the same table (and the same bytes) with any numpy.

Range: a single octave is a blend of the 2^n corner terms g_c . (p - c) with weights w_c(p) that sum to 1, so
|noise| <= max over p in the cell of sum_c w_c(p) max_g g . (p - c), whatever the hash: for gradients with one zero
component and the others +-1 (both tables here), max_g g . d = |d|_1 - min_i |d_i|. Maximised numerically (L-BFGS-B
from 300 starts; the maximiser is not the cell centre, where the sum is 1 in 3D and 1.5 in 4D) this gives
:data:`NOISE3_BOUND` = 1.0364 (1.036354 at p = (0.4815, 0.5, 0.6447) and its mirror images) and :data:`NOISE4_BOUND`
= 1.5366 (1.536582 at p = (0.4816, 0.5, 0.3564, 0.4919) and its images), rounded up. The bound needs all 2^n corners
to hold their best gradient at once; a search of the real 4D noise (2e7 random points over 5 seeds, the 40 largest
of every 1e6 refined by L-BFGS-B) found 1.255 (seed 0 near (-294.49, -6195.53, -5054.89, 5417.65)), so the often
quoted +-1.1 does not hold for 4D. An fBm with weights summing to 1 keeps the same bound.

Precision: lattice coordinates are split into an int64 cell and a fraction in float64 before anything else, so a
time of 1e6 s keeps full sub-frame detail whatever dtype the fractions are then evaluated in. ``noise3`` has
Perlin's period of 256 (it is the reference); ``noise4`` folds every byte of the 32-bit cell index through the
permutation (:func:`_fold`), so its lattice repeats only after 2**32 cells on each axis and long animations show no
wrap-around.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError

__all__ = ["PERLIN_PERMUTATION", "NOISE3_BOUND", "NOISE4_BOUND", "permutation", "fade", "splitmix64",
           "ImprovedNoise", "TimeSlicedFbm4", "fbm_weights"]

#: |noise3| and |noise4| never exceed these (see the module docstring: the maximum over a cell of the best-case
#: blend of corner terms, rounded up in the 4th decimal).
NOISE3_BOUND = 1.0364
NOISE4_BOUND = 1.5366

# Ken Perlin's permutation from the reference ImprovedNoise.java.
PERLIN_PERMUTATION: tuple[int, ...] = (
    151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30, 69, 142, 8, 99, 37,
    240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94, 252, 219, 203, 117, 35, 11, 32, 57, 177,
    33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171, 168, 68, 175, 74, 165, 71, 134, 139, 48, 27, 166, 77, 146,
    158, 231, 83, 111, 229, 122, 60, 211, 133, 230, 220, 105, 92, 41, 55, 46, 245, 40, 244, 102, 143, 54, 65, 25,
    63, 161, 1, 216, 80, 73, 209, 76, 132, 187, 208, 89, 18, 169, 200, 196, 135, 130, 116, 188, 159, 86, 164, 100,
    109, 198, 173, 186, 3, 64, 52, 217, 226, 250, 124, 123, 5, 202, 38, 147, 118, 126, 255, 82, 85, 212, 207, 206,
    59, 227, 47, 16, 58, 17, 182, 189, 28, 42, 223, 183, 170, 213, 119, 248, 152, 2, 44, 154, 163, 70, 221, 153,
    101, 155, 167, 43, 172, 9, 129, 22, 39, 253, 19, 98, 108, 110, 79, 113, 224, 232, 178, 185, 112, 104, 218, 246,
    97, 228, 251, 34, 242, 193, 238, 210, 144, 12, 191, 179, 162, 241, 81, 51, 145, 235, 249, 14, 239, 107, 49, 192,
    214, 31, 181, 199, 106, 157, 184, 84, 204, 176, 115, 121, 50, 45, 127, 4, 150, 254, 138, 236, 205, 93, 222, 114,
    67, 29, 24, 72, 243, 141, 128, 195, 78, 66, 215, 61, 156, 180,
)

# Perlin 2002 gradients: the 12 edge midpoints of the cube, padded to 16 with (1,1,0), (-1,1,0), (0,-1,1),
# (0,-1,-1) so that ``hash & 15`` selects one; this table is exactly his ``grad(hash, x, y, z)``.
_G3 = np.array([[1, 1, 0], [-1, 1, 0], [1, -1, 0], [-1, -1, 0],
                [1, 0, 1], [-1, 0, 1], [1, 0, -1], [-1, 0, -1],
                [0, 1, 1], [0, -1, 1], [0, 1, -1], [0, -1, -1],
                [1, 1, 0], [0, -1, 1], [-1, 1, 0], [0, -1, -1]], dtype=np.float64)

# 4D: the 32 edge midpoints of the tesseract, (0, +-1, +-1, +-1) and its coordinate permutations.
_G4 = np.array([g for zero in range(4) for g in
                (np.insert(np.array(s, dtype=np.float64), zero, 0.0)
                 for s in [(a, b, c) for a in (1, -1) for b in (1, -1) for c in (1, -1)])])
_G4_BY_DTYPE: dict = {}

_MASK64 = (1 << 64) - 1
CORNER_CACHE_BYTES = 512 * 2 ** 20


_GOLDEN64 = 0x9E3779B97F4A7C15


def splitmix64(state):
    """splitmix64 (Steele, Lea, Flood 2014): the 64-bit output for generator state ``state`` (the state then
    advances by 0x9E3779B97F4A7C15), in exact integer arithmetic.

    ``state`` is a Python int (returns an int) or a numpy integer or array (taken as uint64; returns uint64, the
    products wrapping modulo 2^64, as intended). The engine's one definition: the permutation shuffle here and
    the flame's hashed random numbers both use it.

    >>> hex(splitmix64(0))  # the reference implementation's first output from seed 0
    '0xe220a8397b1dcdaf'
    >>> int(splitmix64(np.array([0], dtype=np.uint64))[0]) == splitmix64(0)
    True
    """
    if isinstance(state, int):
        z = (state + _GOLDEN64) & _MASK64
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK64
        return z ^ (z >> 31)
    with np.errstate(over="ignore"):
        z = np.asarray(state, dtype=np.uint64) + np.uint64(_GOLDEN64)
        z ^= z >> np.uint64(30)
        z *= np.uint64(0xBF58476D1CE4E5B9)
        z ^= z >> np.uint64(27)
        z *= np.uint64(0x94D049BB133111EB)
        z ^= z >> np.uint64(31)
    return z


def permutation(seed: int | None = None) -> NDArray[np.int32]:
    """The doubled (512-entry) permutation table for ``seed``.

    ``seed=None`` gives Perlin's reference table; an integer gives a Fisher-Yates shuffle of 0..255 driven by
    splitmix64, identical on every platform and numpy version.

    >>> int(permutation(None)[0]), int(permutation(None)[256])
    (151, 151)
    """
    if seed is None:
        p = list(PERLIN_PERMUTATION)
    else:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise ParameterError(f"seed must be an integer, got {seed!r}")
        state = int(seed) & _MASK64
        p = list(range(256))
        for i in range(255, 0, -1):
            r = splitmix64(state)
            state = (state + _GOLDEN64) & _MASK64
            j = r % (i + 1)
            p[i], p[j] = p[j], p[i]
    return np.array(p + p, dtype=np.int32)


def fade(t: NDArray) -> NDArray:
    """Perlin's quintic fade 6t^5 - 15t^4 + 10t^3 (C2-continuous, so the noise has continuous 2nd derivatives)."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


def _split(x: NDArray, dtype) -> tuple[NDArray, NDArray]:
    """Integer cell (int64) and fraction in ``dtype``; the subtraction is done in float64 (see module docstring)."""
    x = np.asarray(x, dtype=np.float64)
    cell = np.floor(x)
    return cell.astype(np.int64), (x - cell).astype(dtype, copy=False)


def _check_finite(name: str, *arrays: NDArray) -> None:
    for a in arrays:
        if not np.all(np.isfinite(a)):
            bad = int(np.count_nonzero(~np.isfinite(a)))
            raise ParameterError(f"{name}: {bad} coordinate(s) are NaN or infinite; pass finite values")
        if a.size and float(np.max(np.abs(a))) >= 2.0 ** 52:
            raise ParameterError(f"{name}: coordinates must stay below 2**52 in magnitude so the lattice cell is "
                                 f"exact; reduce the frequency, speed or time")


def fbm_weights(octaves: int, gain: float) -> NDArray[np.float64]:
    """Amplitude of each octave, normalised to sum to 1 so the fBm stays in the range of a single octave."""
    if octaves == 0:
        return np.zeros(0)
    w = gain ** np.arange(octaves, dtype=np.float64)
    return w / w.sum()


# A fixed offset per octave so octaves do not share a lattice point at the origin (where every octave is 0).
_OCTAVE_SHIFT = np.array([0.3183098862, 0.5772156649, 0.7071067812, 0.1414213562], dtype=np.float64) * 17.0


class ImprovedNoise:
    """Improved Perlin noise with a seeded permutation.

    Parameters
    ----------
    seed
        ``None`` for Perlin's own permutation (reference values), or an integer.

    Examples
    --------
    >>> round(float(ImprovedNoise().noise3(3.14, 42, 7)), 6)
    0.13692
    """

    def __init__(self, seed: int | None = None):
        self.seed = seed
        self.p = permutation(seed)
        self._pg = (self.p & 31).astype(np.intp)  # the permutation's last step fused with the gradient choice

    # ----- 3D: Perlin 2002 exactly -------------------------------------------------------------------------
    def noise3(self, x: ArrayLike, y: ArrayLike, z: ArrayLike, dtype=np.float64) -> NDArray:
        """Perlin's improved noise at scattered points (period 256, as in the reference)."""
        x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x, y, z)))
        _check_finite("noise3", x, y, z)
        p = self.p
        (X, fx), (Y, fy), (Z, fz) = (_split(v, dtype) for v in (x, y, z))
        X, Y, Z = X & 255, Y & 255, Z & 255
        u, v, w = fade(fx), fade(fy), fade(fz)
        A = p[X] + Y
        AA, AB = p[A] + Z, p[A + 1] + Z
        B = p[X + 1] + Y
        BA, BB = p[B] + Z, p[B + 1] + Z
        g = _G3.astype(dtype)

        def grad(h, gx, gy, gz):
            gv = g[h & 15]
            return gv[..., 0] * gx + gv[..., 1] * gy + gv[..., 2] * gz

        one = dtype(1) if isinstance(dtype, type) else np.dtype(dtype).type(1)
        lerp = lambda t, a, b: a + t * (b - a)  # noqa: E731
        return lerp(w,
                    lerp(v, lerp(u, grad(p[AA], fx, fy, fz), grad(p[BA], fx - one, fy, fz)),
                         lerp(u, grad(p[AB], fx, fy - one, fz), grad(p[BB], fx - one, fy - one, fz))),
                    lerp(v, lerp(u, grad(p[AA + 1], fx, fy, fz - one), grad(p[BA + 1], fx - one, fy, fz - one)),
                         lerp(u, grad(p[AB + 1], fx, fy - one, fz - one),
                              grad(p[BB + 1], fx - one, fy - one, fz - one))))

    # ----- 4D -------------------------------------------------------------------------------------------
    def _fold(self, cell: NDArray) -> NDArray:
        """Hash a 64-bit lattice index to 0..255 through all four low bytes, lowest first, so that cells 256
        apart get unrelated values (a shifted copy would repeat the animation every 256 cells)."""
        p = self.p
        h = p[cell & 255]
        for shift in (8, 16, 24):
            h = p[h + ((cell >> shift) & 255)]
        return h

    def _corners(self, X, Y, Z, fx, fy, fz) -> list:
        """The w-independent part of a lattice layer: for each of the 8 xyz corners, the partial permutation
        hash p[p[p[qx] + qy] + qz], the faded trilinear weight and the offsets to the corner."""
        p = self.p
        u, v, s = fade(fx), fade(fy), fade(fz)
        qx = (self._fold(X), self._fold(X + 1))
        qy = (self._fold(Y), self._fold(Y + 1))
        qz = (self._fold(Z), self._fold(Z + 1))
        wx, wy, wz = (1 - u, u), (1 - v, v), (1 - s, s)
        dx, dy, dz = (fx, fx - 1), (fy, fy - 1), (fz, fz - 1)
        corners = []
        for i in (0, 1):
            hx = p[qx[i]]
            for j in (0, 1):
                hxy = p[hx + qy[j]]
                wxy = wx[i] * wy[j]
                for k in (0, 1):
                    corners.append((p[hxy + qz[k]], wxy * wz[k], dx[i], dy[j], dz[k]))
        return corners

    def _slice(self, corners: list, qw) -> tuple[NDArray, NDArray]:
        """One w-layer of the lattice reduced to ``A + B * tau``.

        For a fixed w cell with folded hash ``qw`` and w-fraction ``tau``, the trilinear (faded) blend of the 8
        corner terms dot(g, (fx - cx, fy - cy, fz - cz, tau)) is A + B * tau with A, B independent of tau. That
        is what lets :class:`TimeSlicedFbm4` reuse a layer for every frame inside one time cell.
        """
        dtype = corners[0][1].dtype
        g4 = _G4_BY_DTYPE.get(dtype)
        if g4 is None:
            g4 = _G4_BY_DTYPE.setdefault(dtype, np.ascontiguousarray(_G4, dtype=dtype))
        q = qw if np.ndim(qw) else int(qw)
        A = np.zeros(corners[0][1].shape, dtype=dtype)
        B = np.zeros_like(A)
        t1, t2 = np.empty_like(A), np.empty_like(A)
        # In place with one gather of the 4 gradient components per corner: the same operations in the same
        # order as A += wt * (gx dx + gy dy + gz dz), B += wt gw (bit-identical), 35 % faster (benchmarks).
        for h, wt, dx, dy, dz in corners:
            g = g4.take(self._pg.take(h + q), axis=0)
            np.multiply(g[..., 0], dx, out=t1)
            np.multiply(g[..., 1], dy, out=t2)
            t1 += t2
            np.multiply(g[..., 2], dz, out=t2)
            t1 += t2
            t1 *= wt
            A += t1
            np.multiply(wt, g[..., 3], out=t2)
            B += t2
        return A, B

    def noise4(self, x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike, dtype=np.float64) -> NDArray:
        """4D improved gradient noise at scattered points, within +-NOISE4_BOUND (see the module docstring; the
        real noise reaches 1.2549, NOISE4_FOUND in tests/engine/test_perlin.py). Values, first and second
        derivatives are continuous (quintic fade)."""
        x, y, z, w = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x, y, z, w)))
        _check_finite("noise4", x, y, z, w)
        (X, fx), (Y, fy), (Z, fz), (W, fw) = (_split(v, dtype) for v in (x, y, z, w))
        corners = self._corners(X, Y, Z, fx, fy, fz)
        A0, B0 = self._slice(corners, self._fold(W))
        A1, B1 = self._slice(corners, self._fold(W + 1))
        n0 = A0 + B0 * fw
        n1 = A1 + B1 * (fw - 1)
        return n0 + fade(fw) * (n1 - n0)

    def fbm4(self, x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike, octaves: int = 4,
             lacunarity: float = 2.0, gain: float = 0.5, dtype=np.float64) -> NDArray:
        """Fractal sum of ``noise4``: octave k samples at lacunarity**k times the coordinates (time included, so
        fine detail also moves faster), weighted by gain**k and normalised so the weights sum to 1."""
        x, y, z, w = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x, y, z, w)))
        out = np.zeros(x.shape, dtype=dtype)
        for k, amp in enumerate(fbm_weights(octaves, gain)):
            f = lacunarity ** k
            o = _OCTAVE_SHIFT * k
            out += dtype(amp) * self.noise4(x * f + o[0], y * f + o[1], z * f + o[2], w * f + o[3], dtype=dtype)
        return out


class TimeSlicedFbm4:
    """fBm of 4D noise at fixed spatial points and a scalar time, cached across calls.

    An LDRM frame samples the same texel directions at one time t, and consecutive frames usually fall into the
    same time cell of every octave. Each octave's value is lerp(fade(tau), A_W + B_W tau, A_{W+1} + B_{W+1}
    (tau - 1)) (see :meth:`ImprovedNoise._slice`), so the expensive hashing is done once per time cell and each
    frame costs a handful of array operations. The result equals :meth:`ImprovedNoise.fbm4` at the same points
    (to rounding); a layer depends only on its cell, so frames come out the same whatever order they are asked in.

    Parameters
    ----------
    noise
        The noise (its seed).
    points
        Spatial coordinates, shape (..., 3), already scaled by the frequency.
    octaves, lacunarity, gain
        As in :meth:`ImprovedNoise.fbm4`.
    dtype
        Working precision of the fractions and sums (float32 for pixels).
    """

    def __init__(self, noise: ImprovedNoise, points: ArrayLike, octaves: int, lacunarity: float, gain: float,
                 dtype=np.float32):
        pts = np.asarray(points, dtype=np.float64)
        if pts.shape[-1:] != (3,):
            raise ParameterError(f"points must have shape (..., 3), got {pts.shape}")
        self.noise = noise
        self.dtype = np.dtype(dtype)
        self.shape = pts.shape[:-1]
        self.weights = fbm_weights(octaves, gain)
        self.scales = lacunarity ** np.arange(octaves, dtype=np.float64)
        self._octaves = []
        for k, f in enumerate(self.scales):
            q = pts * f + _OCTAVE_SHIFT[:3] * k
            _check_finite("fbm points", q)
            self._octaves.append(tuple(_split(q[..., a], self.dtype) for a in range(3)))
        self._layers: list[dict[int, tuple[NDArray, NDArray]]] = [dict() for _ in range(octaves)]
        # The w-independent corner data costs about 48 bytes per point and octave; keep it when that is modest
        # (it halves the cost of a new layer), recompute it otherwise (1024-texel maps).
        n = int(np.prod(self.shape))
        self._keep_corners = n * octaves * 48 <= CORNER_CACHE_BYTES
        self._corner_cache: dict[int, list] = {}

    def _layer(self, k: int, cell: int) -> tuple[NDArray, NDArray]:
        cache = self._layers[k]
        if cell not in cache:
            if len(cache) >= 4:  # keep the recent cells only: frames are baked in order, mostly
                cache.pop(next(iter(cache)))
            corners = self._corner_cache.get(k)
            if corners is None:
                (X, fx), (Y, fy), (Z, fz) = self._octaves[k]
                corners = self.noise._corners(X, Y, Z, fx, fy, fz)
                if self._keep_corners:
                    self._corner_cache[k] = corners
            qw = self.noise._fold(np.array(cell, dtype=np.int64))
            cache[cell] = self.noise._slice(corners, qw)
        return cache[cell]

    def __call__(self, w: float) -> NDArray:
        """The fBm at time coordinate ``w`` (time * speed), shape ``points.shape[:-1]``."""
        w = float(w)
        out = np.zeros(self.shape, dtype=self.dtype)
        for k, (amp, f) in enumerate(zip(self.weights, self.scales)):
            wk = w * f + _OCTAVE_SHIFT[3] * k
            _check_finite("fbm time", np.array(wk))
            cell = int(np.floor(wk))
            tau = self.dtype.type(wk - cell)
            A0, B0 = self._layer(k, cell)
            A1, B1 = self._layer(k, cell + 1)
            n0 = A0 + B0 * tau
            n1 = A1 + B1 * (tau - 1)
            out += self.dtype.type(amp) * (n0 + fade(tau) * (n1 - n0))
        return out

    def nbytes_estimate(self) -> int:
        """Bytes held by the layer cache at its fullest (4 layers x 2 arrays per octave)."""
        n = int(np.prod(self.shape))
        layers = len(self._octaves) * 4 * 2 * n * self.dtype.itemsize
        return layers + (len(self._octaves) * 48 * n if self._keep_corners else 0)
