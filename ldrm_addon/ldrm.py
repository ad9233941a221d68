"""LDRM frames: Perlin noise of (direction, time) -> heat -> colour, on the cube atlas (paper sections 4, 5.2).

For each atlas texel with light-local direction d and time t = frame / fps:

    n      = fBm4(d * frequency, t * speed)                    noise over the sphere and time (section 5.2)
    heat   = 0.5 + 0.5 * tanh(contrast * n + bias)             smooth, strictly inside (0, 1)
    colour = blackbody(t_min + heat * (t_max - t_min))         unit luminance (the paper's colour LUT, Fig. 7)
    I      = (1 - depth) + depth * heat ** gamma               brightness of that direction
    L      = I * colour * level(t) / mean_Omega(I)             energy-preserving radiance

``mean_Omega`` is the solid-angle-weighted mean over the sphere (cube texels do not subtend equal solid angles),
so the map's mean luminance equals ``level(t)`` every frame: switching LDRM on keeps the lamp's average power and
the flicker only redistributes it. ``level(t) = max(0, 1 + flicker * fBm4(c, t * flicker_speed))`` is an optional
global flicker of that mean. Frame N depends only on the parameters and N.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .blackbody import BlackbodyTable, LUMINANCE_REC709
from .cubemap import CubeLayout
from .errors import ParameterError
from .imageio import HALF_MAX
from .params import LdrmParams
from .perlin import CORNER_CACHE_BYTES, ImprovedNoise, TimeSlicedFbm4

__all__ = ["LdrmGenerator", "HALF_MAX", "heat_of_noise"]
# The global flicker level samples the same 4D noise far from the unit sphere's lattice cells, so it is
# independent of the directional pattern.
_LEVEL_POINT = (37.1, -11.3, 5.7)
_LEVEL_OCTAVES = 2


def heat_of_noise(n: NDArray, contrast: float, bias: float) -> NDArray:
    """The LDRM's heat, 0.5 + 0.5 tanh(contrast n + bias), in the precision of the noise ``n`` (float32 for the
    frames, float64 for :meth:`LdrmGenerator.radiance_at`): strictly inside (0, 1), smooth in n.

    >>> heat_of_noise(np.array([0.0], np.float32), 2.0, 0.0)
    array([0.5], dtype=float32)
    """
    t = n.dtype.type
    return t(0.5) + t(0.5) * np.tanh(t(contrast) * n + t(bias))


def memory_limit() -> int:
    """Bytes a bake may use: ``LDRM_MAX_MEMORY_GB`` from the environment, else 4 GiB."""
    import os

    try:
        gb = float(os.environ.get("LDRM_MAX_MEMORY_GB", "4"))
    except ValueError:
        raise ParameterError("LDRM_MAX_MEMORY_GB must be a number of gigabytes, e.g. 8") from None
    if not (gb > 0.0 and np.isfinite(gb)):
        raise ParameterError("LDRM_MAX_MEMORY_GB must be a positive number of gigabytes, e.g. 8")
    return int(gb * 2 ** 30)


def estimate_bytes(params: LdrmParams) -> int:
    """Peak memory of a generator for ``params``, estimated before anything is allocated: per atlas texel the
    directions and weights (float64), per octave the lattice split and cached noise layers (float32/int64), and
    the frame's temporaries."""
    lay = CubeLayout(params.size, params.border)
    texels = lay.width * lay.height
    per_octave = 3 * (8 + 4) + 4 * 2 * 4 + 64  # split cells + fractions, 4 cached layers, slice temporaries
    if texels * params.octaves * 48 <= CORNER_CACHE_BYTES:
        per_octave += 48  # the corner cache, kept only while it is this small (perlin.TimeSlicedFbm4)
    return texels * (3 * 8 * 3 + 8 + params.octaves * per_octave + 64)


class LdrmGenerator:
    """Computes LDRM frames for one parameter set; reuse it for every frame of a bake (it caches noise layers).

    Examples
    --------
    >>> g = LdrmGenerator(LdrmParams(size=8))
    >>> rgb = g.frame(1)
    >>> rgb.shape, rgb.dtype
    ((20, 30, 3), dtype('float32'))
    """

    def __init__(self, params: LdrmParams):
        self.params = p = params
        need, limit = estimate_bytes(p), memory_limit()
        if need > limit:
            raise ParameterError(f"a {p.size}-texel map with {p.octaves} octave(s) needs about {need / 2 ** 30:.1f} "
                                 f"GB of memory, over the limit of {limit / 2 ** 30:.1f} GB; lower the size (or "
                                 f"use Auto Size), or raise LDRM_MAX_MEMORY_GB")
        self.layout = CubeLayout(p.size, p.border)
        dirs = self.layout.texel_directions()
        self.noise = ImprovedNoise(p.seed)
        # float32: pixels; the lattice split is done in float64 inside the noise, so large times stay exact.
        self._fbm = TimeSlicedFbm4(self.noise, dirs * p.frequency, p.octaves, p.lacunarity, p.gain, np.float32)
        w = self.layout.solid_angle_weights()
        self._weights = (w / w.sum()).astype(np.float64)
        self.table = BlackbodyTable(p.t_min, p.t_max)

    def time(self, frame: int) -> float:
        return float(frame) / self.params.fps

    def _heat(self, n: NDArray) -> NDArray[np.float32]:
        p = self.params
        return heat_of_noise(np.asarray(n, dtype=np.float32), p.contrast, p.bias)

    def _intensity(self, heat: NDArray) -> NDArray[np.float32]:
        p = self.params
        return np.float32(1.0 - p.depth) + np.float32(p.depth) * heat ** np.float32(p.gamma)

    def heat(self, frame: int) -> NDArray[np.float32]:
        """Heat in [0, 1] per atlas texel (before colour and normalisation)."""
        return self._heat(self._fbm(self.time(frame) * self.params.speed))

    def level(self, frame: int) -> float:
        """Global flicker level: the target mean luminance of the frame."""
        p = self.params
        if p.flicker == 0.0:
            return 1.0
        cached = getattr(self, "_level", None)
        if cached is not None and cached[0] == frame:
            return cached[1]  # a bake asks twice per frame (normalisation, manifest)
        n = self.noise.fbm4(*_LEVEL_POINT, self.time(frame) * p.flicker_speed, octaves=_LEVEL_OCTAVES)
        self._level = (frame, max(0.0, 1.0 + p.flicker * float(n)))
        return self._level[1]

    def _scale(self, frame: int, intensity: NDArray) -> tuple[float, bool]:
        """Factor that brings the frame's mean luminance to ``level``, and whether to fall back to uniform."""
        level = self.level(frame)
        if not self.params.energy_preserving:
            return level, False
        mean = float(np.sum(self._weights * intensity))
        # Only depth = 1 with every direction at heat 0 can make the mean vanish; then fall back to uniform.
        if mean > 1e-30:
            return level / mean, False
        return level, level > 0.0

    def frame(self, frame: int) -> NDArray[np.float32]:
        """Linear Rec.709 radiance, shape (height, width, 3), float32, finite and within the half-float range."""
        heat = self.heat(frame)
        intensity = self._intensity(heat)
        scale, uniform = self._scale(frame, intensity)
        if uniform:
            intensity = np.ones_like(intensity)
        intensity *= np.float32(scale)
        rgb = self.table(heat)
        rgb *= intensity[..., None]
        return np.clip(rgb, 0.0, HALF_MAX, out=rgb)

    def radiance_at(self, directions: NDArray, frame: int, scale: float | None = None) -> NDArray[np.float64]:
        """The continuous LDRM function at arbitrary light-local ``directions`` (..., 3), in float64: what the
        atlas samples. ``scale`` is the frame's normalisation factor (default: the one the baked frame uses),
        so comparing with a lookup in ``frame()`` measures the discretisation alone."""
        p = self.params
        d = np.asarray(directions, dtype=np.float64)
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        q = d * p.frequency
        n = self.noise.fbm4(q[..., 0], q[..., 1], q[..., 2], self.time(frame) * p.speed, octaves=p.octaves,
                            lacunarity=p.lacunarity, gain=p.gain, dtype=np.float64)
        heat = heat_of_noise(n, p.contrast, p.bias)
        intensity = (1.0 - p.depth) + p.depth * heat ** p.gamma
        if scale is None:
            scale, uniform = self._scale(frame, self._intensity(self.heat(frame)))
            if uniform:
                intensity = np.ones_like(intensity)
        rgb = self.table(heat, dtype=np.float64) * (intensity * scale)[..., None]
        return np.clip(rgb, 0.0, HALF_MAX)

    def mean_luminance(self, rgb: NDArray) -> float:
        """Solid-angle-weighted mean luminance of a frame (interior texels only)."""
        y = rgb.astype(np.float64) @ LUMINANCE_REC709
        return float(np.sum(self._weights * y))
