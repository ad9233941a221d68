"""Flame sprite sequences: the paper's lattice fire (Sec. 5.6, Listing 1) and a lattice-Boltzmann flame.

Two models turn a jittered heat source into a heat field in [0, 1] per pixel, frame by frame:

``classic``
    Listing 1 in float32. Each step heat is added inside a circle of radius r around a source point that is
    jittered within the turbulence radius, ``heat * (1 - f / r^2)`` (f the squared distance; optionally
    times a noise, the second falloff of Figure 11), then every cell takes the average of the Listing's four
    neighbour samples, times ``life``, clamped to [0, 1].
``lbm``
    A D2Q9 MRT lattice-Boltzmann flow with Smagorinsky LES, Boussinesq buoyancy and a D2Q5 temperature
    (:mod:`.lbm`); the same jittered source sets the temperature, which the flow carries up.

Listing 1 jitters its source afresh every step, which the lattice averages away (a nearly steady flame);
``sway`` adds a smooth side-to-side wander of the source that the rising heat turns into leaning, curling
tongues (0 is Listing 1 as written).

Sizes: lengths (px), steps and rates are given at a design size (``design_width`` x ``design_height``); a sprite of
another size simulates that flame scaled to fit it (:meth:`FlameParams.resolved`, :func:`scaled`), so the default
flame fits any sprite a user asks for, and ``edge_fade`` fades whatever still reaches the sprite's border.

The heat is coloured with the LDRM's blackbody table (Sec. 5.2, Fig. 7): colour = blackbody(T(heat)) of unit
luminance, times ``intensity * heat^gamma``; alpha = clip(alpha_gain * heat, 0, 1). EXR frames are linear
Rec. 709, half float, premultiplied (associated) alpha as OpenEXR defines it; PNG frames are sRGB-encoded
with straight alpha as PNG defines it. The manifest says so, and stores each frame's flame power.

Sequence: frame ``start_frame`` is the state after ``warmup`` rise times (the steps heat needs to rise through
the image), each later frame ``steps_per_frame`` steps on. Every frame is a pure function of the parameters
and its number: the simulation always starts from step 0 (a bake of frames 3-4 equals frames 3-4 of a bake of
1-4, byte for byte). Randomness is a splitmix64 hash of (seed, stream, step, index) in integer arithmetic, so
the bytes are the same on every platform and numpy version.

Seamless loop (``loop``): with L = loop_frames and K = loop_blend, raw frames R_0 .. R_{L+K-1} are simulated
and loop frame i is R_i for i >= K, and ``w R_i + (1 - w) R_{i+L}`` with w = (i + 1) / (K + 1) for i < K: the
first K frames cross-fade from the frames that follow R_{L-1} in the simulation (so L-1 -> 0 continues the
motion) into the loop's own start. The seam's remaining jump, 1/(K+1) of the difference of two unrelated
frames, is spread over the K blended frames.
"""

from __future__ import annotations

import math
import os
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from . import lbm as _lbm
from . import naming
from . import validate
# The flame's parameters live with the engine's other parameter dataclasses (params.py); re-exported here.
from .params import (CLASSIC_RISE, FILE_FORMATS, LBM_RISE_FRACTION, MODELS, FlameParams,  # noqa: F401
                     scaled)
from .bake import FrameBake, Progress
from .blackbody import LUMINANCE_REC709, BlackbodyTable
from .errors import ParameterError
from .imageio import HALF_MAX
from .perlin import splitmix64 as _splitmix64  # the engine's one splitmix64, for ints and uint64 arrays

__all__ = ["FlameParams", "MODELS", "FILE_FORMATS", "CLASSIC_RISE", "HALF_MAX", "MAX_BYTES", "ClassicFire",
           "LbmFire", "FlameSequence", "flame_rgba", "srgb_encode", "flame_manifest", "flame_frame_bake",
           "bake_flame", "hash_uniform", "scaled", "edge_window"]

#: Smallest margin of the LBM domain: the sponge layer of the open boundaries lives in it.
LBM_MARGIN = 16
#: Memory limit of one flame simulation, bytes (the LBM solver has its own, equal, limit).
MAX_BYTES = _lbm.MAX_BYTES
#: Loops whose raw frames need less than this are kept in memory during a bake instead of re-simulated.
LOOP_CACHE_BYTES = 256 * 2 ** 20
PATTERN_EXR = naming.FLAME_PATTERN_EXR  # file names: naming.py
PATTERN_PNG = naming.FLAME_PATTERN_PNG

_MASK64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
# Hash streams: one per use, so e.g. the jitter never correlates with the falloff noise.
_STREAM_JITTER = 1
_STREAM_FALLOFF = 2
_STREAM_SWAY = 3
_JITTER_TRIES = 8  # rejection samples per step for a point in the unit disc; all 8 miss with p = 4e-6


# ---------------------------------------------------------------------------------------------- randomness
def hash_uniform(seed: int, stream: int, step, index) -> NDArray[np.float64]:
    """Uniform numbers in [0, 1), a pure function of (seed, stream, step, index): integer arrays ``step`` and
    ``index`` broadcast. 53 bits each, exact in float64; identical on every platform."""
    key = _splitmix64(_splitmix64(seed & _MASK64) ^ (stream & _MASK64))
    with np.errstate(over="ignore"):
        s = np.asarray(step, dtype=np.int64).astype(np.uint64)
        i = np.asarray(index, dtype=np.int64).astype(np.uint64)
        z = _splitmix64(np.uint64(key) ^ (s * np.uint64(_GOLDEN)))
        z = _splitmix64(z ^ (i * np.uint64(0xD1B54A32D192ED03)))
    return (z >> np.uint64(11)).astype(np.float64) * 2.0 ** -53


def _sway(seed: int, steps: NDArray[np.int64], period: float) -> NDArray[np.float64]:
    """Smooth noise in [-1, 1] of the step number: hashed values every ``period`` steps, joined by smoothstep
    (value noise), so the source wanders instead of jumping."""
    x = steps / period
    i = np.floor(x)
    f = x - i
    i = i.astype(np.int64)
    a = hash_uniform(seed, _STREAM_SWAY, i, 0) * 2.0 - 1.0
    b = hash_uniform(seed, _STREAM_SWAY, i + 1, 0) * 2.0 - 1.0
    return a + (b - a) * (f * f * (3.0 - 2.0 * f))


def _disc_jitter(seed: int, steps: NDArray[np.int64]) -> NDArray[np.float64]:
    """A point uniform in the unit disc per step, shape (n, 2): the first of 8 hashed candidates in the square
    [-1, 1]^2 that falls inside (no trigonometry, so no libm differences between platforms)."""
    k = np.arange(2 * _JITTER_TRIES)
    u = hash_uniform(seed, _STREAM_JITTER, steps[:, None], k[None, :]) * 2.0 - 1.0
    cand = u.reshape(len(steps), _JITTER_TRIES, 2)
    inside = (cand ** 2).sum(axis=2) < 1.0
    first = np.argmax(inside, axis=1)
    pick = cand[np.arange(len(steps)), first]
    pick[~inside.any(axis=1)] = 0.0
    return pick


# ---------------------------------------------------------------------------------------------- the source
class _Source:
    """The jittered circular heat source of Listing 1, in simulation cells (x right, y up, cell centres at
    integer + 0.5). ``stamp(step)`` gives the block of cells it covers and its falloff there.

    Listing 1 jitters the centre afresh every step (white noise within the turbulence radius): the lattice
    averages that away, so the flame hardly moves. ``sway`` adds a smooth side-to-side wander (period
    ``sway_period`` frames), which the rising heat carries up as leaning, curling tongues."""

    _CHUNK = 1024  # steps whose jitter is hashed at once

    def __init__(self, p: FlameParams, x0: float, y0: float, nx: int, ny: int):
        self.seed, self.r, self.turb, self.noise = p.seed, p.radius, p.turbulence, p.falloff_noise
        self.sway, self.period = p.sway, p.sway_period * p.frame_steps
        self.x0, self.y0, self.nx, self.ny = x0, y0, nx, ny
        self._chunk_start = None
        self._jit = None

    def centre(self, step: int) -> tuple[float, float]:
        c = step // self._CHUNK
        if self._chunk_start != c:
            steps = np.arange(c * self._CHUNK, (c + 1) * self._CHUNK, dtype=np.int64)
            self._jit = self.turb * _disc_jitter(self.seed, steps)
            if self.sway > 0.0:
                self._jit[:, 0] += self.sway * _sway(self.seed, steps, self.period)
            self._chunk_start = c
        dx, dy = self._jit[step - c * self._CHUNK]
        return self.x0 + dx, self.y0 + dy

    def stamp(self, step: int) -> tuple[slice, slice, NDArray[np.float32]] | None:
        """(rows, cols, falloff) of the cells within the circle at ``step`` (falloff 0 outside the circle,
        1 - f / r^2 inside, times the Figure 11 noise if any); None if the circle misses the domain."""
        a, b = self.centre(step)
        r = self.r
        c0, c1 = max(int(math.floor(a - r)), 0), min(int(math.ceil(a + r)) + 1, self.nx)
        r0, r1 = max(int(math.floor(b - r)), 0), min(int(math.ceil(b + r)) + 1, self.ny)
        if c0 >= c1 or r0 >= r1:
            return None
        # float64 for the geometry: the circle's position is sub-pixel and f / r^2 is a difference near 1.
        dx = np.arange(c0, c1) + 0.5 - a
        dy = np.arange(r0, r1) + 0.5 - b
        fall = 1.0 - (dy[:, None] ** 2 + dx[None, :] ** 2) / (r * r)
        np.maximum(fall, 0.0, out=fall)
        if self.noise > 0.0:
            idx = np.arange(r0, r1)[:, None] * self.nx + np.arange(c0, c1)[None, :]
            fall *= 1.0 - self.noise * hash_uniform(self.seed, _STREAM_FALLOFF, step, idx)
        return slice(r0, r1), slice(c0, c1), fall.astype(np.float32)


def _check_memory(what: str, nbytes: float) -> None:
    if nbytes > MAX_BYTES:
        raise ParameterError(f"{what} needs {nbytes / 2 ** 20:.0f} MiB, above the {MAX_BYTES / 2 ** 20:.0f} MiB "
                             f"limit; lower the width, height or margin")


# ---------------------------------------------------------------------------------------------- classic
class ClassicFire:
    """Listing 1 on a float32 lattice of (height + margin) x (width + 2 margin) cells.

    Orientation: Listing 1 reads T(x, y+1), T(x-1, y-1), T(x+1, y-1) and T(x, y-2) in texture coordinates,
    which have y up. Three of the four samples lie below the cell, so heat moves toward +y by 3/4 cell per
    step: up in the texture. The lattice is stored with row 0 = y 0 at the bottom and flipped when it becomes
    an image, whose row 0 is the top (OpenImageIO's order), so the flames rise in the picture too.

    Edges (Figure 10, right): Listing 1 sets a border of cells to 0 and samples it, so every flame that
    comes near a side loses heat into it. Here the lattice is wider and taller than the image by ``margin``,
    its sides are zero-flux (ghost columns replicate their neighbours, so the diagonal samples bring back
    exactly what they take) and its top is an outflow (the ghost row replicates the top row, so heat leaves
    without being sucked out). The bottom is cold inflow (ghost rows 0): fresh air enters from below, where
    the source is. ``edges="listing"`` reproduces Listing 1's border instead, on the image alone, for
    comparison.

    Floor: heat is clamped to [FLOOR, 1] rather than [0, 1], FLOOR = 2^-24, and reported minus FLOOR. The
    flame's tails otherwise decay through the float32 subnormals (0.5-3 % of the cells at steady state), whose
    arithmetic can cost ~100 cycles per value on Intel CPUs (measured here, on an AMD EPYC: up to 10 % of
    the step). 2^-24 is the smallest half-float step and 1/250 of a 16-bit PNG step: invisible.
    """

    FLOOR = np.float32(2.0 ** -24)

    def __init__(self, params: FlameParams, edges: str = "zero-flux"):
        if edges not in ("zero-flux", "listing"):
            raise ParameterError(f"edges must be 'zero-flux' or 'listing', got {edges!r}")
        self.params = p = params
        self.edges = edges
        self.m = p.margin if edges == "zero-flux" else 0
        self.nx, self.ny = p.width + 2 * self.m, p.height + self.m
        self.wp = self.nx + 2
        _check_memory(f"a classic flame of {self.nx} x {self.ny} cells", 4.0 * 3 * (self.ny + 3) * self.wp)
        # Two lattices (ping-pong) with ghosts: rows 0-1 below y = 0, one row above y = ny - 1; one column each
        # side. float32: heat in [0, 1] with 24 bits, the point of the paper's change from 8-bit integers.
        # Flat, 64-byte aligned rows: the four samples are then contiguous 1D slices at fixed offsets.
        n = _lbm.padded_length((self.ny + 3) * self.wp)
        self._a, self._b = _lbm.aligned_zeros((2, n))
        self._a[:] = self._b[:] = self.FLOOR
        self._a[:2 * self.wp] = self._b[:2 * self.wp] = 0.0   # cold inflow below the lattice
        if edges == "listing":
            self._listing_border(self._a)
            self._listing_border(self._b)
        self._tmp = _lbm.aligned_zeros(self.ny * self.wp)
        self.source = _Source(p, self.m + p.source_x * p.width, p.source_y * p.height, self.nx, self.ny)
        self.scale = np.float32(p.life / 4.0)
        self.heat = np.float32(p.heat)
        self.steps = 0

    def _grid(self, a: NDArray) -> NDArray:
        return a[:(self.ny + 3) * self.wp].reshape(self.ny + 3, self.wp)

    @property
    def lattice(self) -> NDArray[np.float32]:
        """Interior heat (including FLOOR), y up (row 0 at the bottom), a view."""
        return self._grid(self._a)[2:self.ny + 2, 1:self.nx + 1]

    def image(self) -> NDArray[np.float32]:
        """Heat of the image pixels, (height, width), row 0 at the top (a new array)."""
        p = self.params
        img = self.lattice[:p.height, self.m:self.m + p.width][::-1] - self.FLOOR
        return np.maximum(img, np.float32(0.0), out=img)

    def state(self):
        return (self.steps, self._a.copy())

    def restore(self, state) -> None:
        self.steps, a = state
        self._a[...] = a

    def advance(self, n: int) -> None:
        for _ in range(n):
            self._step()

    def _step(self) -> None:
        ny, nx, wp, t = self.ny, self.nx, self.wp, self._tmp
        a, b = self._a, self._b
        ga = self._grid(a)
        if self.edges == "zero-flux":
            ga[ny + 2, :] = ga[ny + 1, :]      # open top: zero gradient
            ga[:, 0] = ga[:, 1]                # zero-flux sides
            ga[:, nx + 1] = ga[:, nx]
        # Listing 1: T(x, y+1) + T(x-1, y-1) + T(x+1, y-1) + T(x, y-2). Row r = y + 2, flat k = r wp + c, so
        # the samples are at k + wp, k - wp - 1, k - wp + 1, k - 2 wp over the interior rows (the ghost columns
        # in between get values too, which the next step's ghost update replaces).
        k0, k1 = 2 * wp, (ny + 2) * wp
        np.add(a[k0 + wp:k1 + wp], a[k0 - wp - 1:k1 - wp - 1], out=t)
        t += a[k0 - wp + 1:k1 - wp + 1]
        t += a[k0 - 2 * wp:k1 - 2 * wp]
        st = self.source.stamp(self.steps)
        if st is not None:
            rows, cols, fall = st
            # Inside the circle the cell's own heat is sampled too, plus the falloff (Listing 1).
            add = ga[2:ny + 2, 1:nx + 1][rows, cols] + self.heat * fall
            t.reshape(ny, wp)[:, 1:nx + 1][rows, cols] += np.where(fall > 0.0, add, np.float32(0.0))
        t *= self.scale
        np.clip(t, self.FLOOR, np.float32(1.0), out=b[k0:k1])
        if self.edges == "listing":
            self._listing_border(b)
        self._a, self._b = b, a
        self.steps += 1

    def _listing_border(self, buf: NDArray) -> None:
        # Listing 1 computes x in [1, width-2) and y in [3, height-1) and writes 0 elsewhere (with the ghost
        # cells, which nothing samples in this mode, also 0).
        g, nx, ny = self._grid(buf), self.nx, self.ny
        g[:, :2] = 0.0
        g[:, nx - 1:] = 0.0
        g[:5, :] = 0.0
        g[ny + 1:, :] = 0.0


# ---------------------------------------------------------------------------------------------- lbm
class LbmFire:
    """The :class:`~.lbm.LbmSolver` flame on (width + 2 m) x (height + m) cells, m = max(margin, LBM_MARGIN)
    (at most the height):
    a wall at the bottom, open sides and top inside a sponge m cells deep, so the sponge is never in the
    picture. The source relaxes the temperature toward 1 by ``lbm_source_rate * falloff`` per step."""

    def __init__(self, params: FlameParams):
        self.params = p = params
        # the solver's sponge may be at most half the domain, (height + m) / 2: sprites under LBM_MARGIN px
        # tall get a thinner one
        self.m = min(max(p.margin, LBM_MARGIN), p.height)
        self.nx, self.ny = p.width + 2 * self.m, p.height + self.m
        self.solver = _lbm.LbmSolver(
            self.nx, self.ny, tau=p.lbm_tau, smagorinsky=p.lbm_smagorinsky,
            buoyancy=_lbm.buoyancy_for_speed(p.lbm_speed, self.ny), diffusivity=p.lbm_diffusivity,
            cooling=p.lbm_cooling, boundary="open", sponge=self.m)
        self.source = _Source(p, self.m + p.source_x * p.width, p.source_y * p.height, self.nx, self.ny)
        self.rate = np.float32(p.lbm_source_rate)

    @property
    def steps(self) -> int:
        return self.solver.steps

    def state(self):
        return self.solver.state()

    def restore(self, state) -> None:
        self.solver.restore(state)

    def advance(self, n: int) -> None:
        s = self.solver
        for _ in range(n):
            st = self.source.stamp(s.steps)
            if st is not None:
                rows, cols, fall = st
                s.relax_temperature(rows, cols, fall * self.rate)
            s.step()

    def image(self) -> NDArray[np.float32]:
        p = self.params
        t = self.solver.temperature()[:p.height, self.m:self.m + p.width][::-1]
        return np.clip(t, 0.0, 1.0).astype(np.float32)


def _make_sim(p: FlameParams):
    return ClassicFire(p) if p.model == "classic" else LbmFire(p)


# ---------------------------------------------------------------------------------------------- sequence
def edge_window(width: int, height: int, fade: float) -> NDArray[np.float32] | None:
    """(height, width) float32 weights: 0 on the outermost row and column, rising smoothly (smoothstep) to 1
    over a band ``fade`` x min(width, height) pixels wide (at least one pixel); None for ``fade`` 0. Whatever
    a flame sends to its sprite's border fades out there instead of being cut."""
    if fade <= 0.0:
        return None
    band = max(1.0, fade * min(width, height))

    def ramp(n: int) -> NDArray[np.float64]:
        i = np.arange(n)
        d = np.clip(np.minimum(i, n - 1 - i) / band, 0.0, 1.0)
        return d * d * (3.0 - 2.0 * d)

    return (ramp(height)[:, None] * ramp(width)[None, :]).astype(np.float32)


class FlameSequence:
    """Heat images of a flame sequence by frame number; call :meth:`heat` in any order (in increasing order
    is fastest: the simulation then runs once)."""

    def __init__(self, params: FlameParams):
        self.params = p = params.resolved()   # lengths in the sprite's pixels
        self._fade = edge_window(p.width, p.height, p.edge_fade)
        self._sim = None
        self._raw_index = None     # raw frame the simulator currently holds
        self._cache: dict[int, NDArray] = {}
        self._checkpoint = None    # (raw index, simulator state)
        self.steps_simulated = 0
        if p.loop:
            need = 2 * p.loop_blend * p.width * p.height * 4
            if need > MAX_BYTES:
                raise ParameterError(f"a loop that cross-fades {p.loop_blend} frames of {p.width} x {p.height} "
                                     f"keeps {need / 2 ** 20:.0f} MiB of frames, above the "
                                     f"{MAX_BYTES / 2 ** 20:.0f} MiB limit; lower loop_blend")

    def raw_steps(self, i: int) -> int:
        """Simulation steps before raw frame i."""
        return self.params.warmup_steps + i * self.params.frame_steps

    def loop_index(self, frame: int) -> int:
        p = self.params
        i = frame - p.start_frame
        if p.loop:
            return i % p.loop_frames
        if i < 0:
            raise ParameterError(f"frame {frame} is before the flame's start frame {p.start_frame}; set "
                                 f"start_frame to {frame} or earlier, or switch the loop on")
        return i

    def _sim_to(self, i: int) -> NDArray[np.float32]:
        """Raw frame i from the simulator, advancing it (or restarting it from a checkpoint or step 0)."""
        if self._sim is None or self._raw_index > i:
            if self._checkpoint is not None and self._checkpoint[0] <= i:
                self._sim = self._sim or _make_sim(self.params)
                self._sim.restore(self._checkpoint[1])
                self._raw_index = self._checkpoint[0]
            else:
                self._sim = _make_sim(self.params)
                self._sim.advance(self.raw_steps(0))
                self.steps_simulated += self.raw_steps(0)
                self._raw_index = 0
        n = self.raw_steps(i) - self.raw_steps(self._raw_index)
        self._sim.advance(n)
        self.steps_simulated += n
        self._raw_index = i
        return self._sim.image()

    def raw(self, i: int) -> NDArray[np.float32]:
        """Raw (unblended) frame i after the warm-up, a new array."""
        if i in self._cache:
            return self._cache[i].copy()
        return self._sim_to(i)

    def _fill_loop(self) -> None:
        """One pass over raw frames 0 .. L+K-1 keeping those the blend needs (and all of them if they fit
        LOOP_CACHE_BYTES), with a checkpoint after frame K-1 for the rest."""
        p = self.params
        big, k = p.loop_frames, p.loop_blend
        keep_all = (big + k) * p.width * p.height * 4 <= LOOP_CACHE_BYTES
        for i in range(big + k):
            img = self._sim_to(i)
            if keep_all or i < k or i >= big:
                self._cache[i] = img
            if i == k - 1 and not keep_all:
                self._checkpoint = (i, self._sim.state())

    def heat(self, frame: int) -> NDArray[np.float32]:
        """The heat image of ``frame``, (height, width) float32 in [0, 1], row 0 at the top."""
        p = self.params
        i = self.loop_index(frame)
        if not p.loop or i >= p.loop_blend:
            out = self.raw(i)
        else:
            if (i + p.loop_frames) not in self._cache:
                self._fill_loop()
            w = np.float32((i + 1) / (p.loop_blend + 1))
            out = self._cache[i] * w
            out += self._cache[i + p.loop_frames] * (np.float32(1.0) - w)
        if self._fade is not None:
            out *= self._fade
        return out


# ---------------------------------------------------------------------------------------------- colour
def srgb_encode(linear: NDArray) -> NDArray[np.float32]:
    """IEC 61966-2-1 sRGB transfer function of linear values in [0, 1] (clipped first)."""
    x = np.clip(np.asarray(linear, dtype=np.float32), 0.0, 1.0)
    lo = x * np.float32(12.92)
    hi = np.float32(1.055) * np.power(x, np.float32(1 / 2.4)) - np.float32(0.055)
    return np.where(x <= np.float32(0.0031308), lo, hi).astype(np.float32)


def flame_rgba(heat: NDArray, params: FlameParams, table: BlackbodyTable | None = None,
               file_format: str = "exr") -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Colour a heat image: returns (rgba, emission).

    ``emission = blackbody(heat) * intensity * heat^gamma`` (linear Rec. 709, the blackbody colour has unit
    luminance) and ``alpha = clip(alpha_gain * heat, 0, 1)``. For EXR, rgba is (emission, alpha): premultiplied
    alpha, linear. For PNG, rgba is straight alpha with the colour sRGB-encoded: colour = emission / alpha
    (emission where alpha is 0), clipped to [0, 1] first.
    """
    if file_format not in FILE_FORMATS:
        raise ParameterError(f"file format must be one of {', '.join(FILE_FORMATS)}, got {file_format!r}")
    p = params
    table = table or BlackbodyTable(p.t_min, p.t_max)
    h = np.asarray(heat, dtype=np.float32)
    if not np.isfinite(h).all():
        raise ParameterError(f"heat must be finite, got {int((~np.isfinite(h)).sum())} NaN or infinite value(s)")
    h = np.clip(h, 0.0, 1.0)
    level = np.power(h, np.float32(p.gamma)) * np.float32(p.intensity)
    emission = table(h) * level[..., None]
    np.minimum(emission, np.float32(HALF_MAX), out=emission)
    alpha = np.clip(h * np.float32(p.alpha_gain), 0.0, 1.0)
    rgba = np.empty(h.shape + (4,), np.float32)
    rgba[..., 3] = alpha
    if file_format == "exr":
        rgba[..., :3] = emission
    else:
        safe = np.where(alpha > 0.0, alpha, np.float32(1.0))
        rgba[..., :3] = srgb_encode(emission / safe[..., None])
    return rgba, emission


# ---------------------------------------------------------------------------------------------- baking
def flame_manifest(params: FlameParams, file_format: str = "exr") -> dict:
    p = params
    sim = params.resolved()
    if file_format == "exr":
        pixels = {"type": "half", "channels": ["R", "G", "B", "A"], "colorspace": "Linear Rec.709",
                  "transfer": "linear", "alpha": "premultiplied", "compression": "zip"}
    else:
        pixels = {"type": "uint8" if file_format == "png8" else "uint16", "channels": ["R", "G", "B", "A"],
                  "colorspace": "sRGB", "transfer": "sRGB (IEC 61966-2-1) on R, G, B; alpha linear",
                  "alpha": "straight", "clipping": "colour / alpha clipped to [0, 1] before encoding"}
    pixels.update({"width": p.width, "height": p.height, "orientation": "row 0 is the top; flames rise",
                   "colour": "blackbody(t_min + heat * (t_max - t_min)) * intensity * heat^gamma, the "
                             "blackbody colour of unit luminance (the LDRM table)",
                   "alpha_curve": "clip(alpha_gain * heat, 0, 1)"})
    loop = {"enabled": p.loop}
    if p.loop:
        loop.update({"frames": p.loop_frames, "blend": p.loop_blend,
                     "method": "frame i = R_i for i >= blend, else w R_i + (1 - w) R_(i + frames) with "
                               "w = (i + 1) / (blend + 1); R_j = raw frame j; frame numbers wrap modulo "
                               "frames from start_frame"})
    return {"kind": "flame", "format": "flame-sprite-sequence", "format_version": 1, "model": p.model,
            "seed": p.seed, "parameters": p.to_dict(), "pixels": pixels,
            "sequence": {"start_frame": p.start_frame, "warmup_steps": sim.warmup_steps,
                         "steps_per_frame": sim.frame_steps, "loop": loop},
            "simulated": sim.to_dict(),
            "flame_power": {"key": "flame_power",
                            "definition": "sum of heat in [0, 1] over the frame's pixels (total emitted heat)",
                            "luminance_key": "luminance",
                            "luminance_definition": "sum over the pixels of the Rec. 709 luminance of the "
                                                    "linear emission (before any PNG clipping)"}}


def flame_frame_bake(params: FlameParams, out_dir: str | os.PathLike, first: int, last: int,
                     file_format: str = "exr", pattern: str | None = None, only: tuple[int, int] | None = None,
                     resume: bool = True, auto_size: dict | None = None) -> FrameBake:
    """A :class:`~.bake.FrameBake` of flame frames ``first..last`` (``step()`` per frame for progress and
    cancelling, then ``commit()``; or ``run()``). Frames are computed from the start of the sequence whatever
    ``first`` or ``only`` is, so any chunk gives the same bytes as a full bake. ``auto_size``: how the lattice
    was chosen (:func:`ldrm_addon.flame_size.choose_height`), for the manifest."""
    if file_format not in FILE_FORMATS:
        raise ParameterError(f"file format must be one of {', '.join(FILE_FORMATS)}, got {file_format!r}")
    pattern = pattern or (PATTERN_EXR if file_format == "exr" else PATTERN_PNG)
    seq = FlameSequence(params)
    if not params.loop:
        seq.loop_index(validate.frame_range(first, last)[0])  # frames before the start fail before any work
    table = BlackbodyTable(params.t_min, params.t_max)
    lum = LUMINANCE_REC709.astype(np.float32)

    def compute(frame: int):
        heat = seq.heat(frame)
        rgba, emission = flame_rgba(heat, params, table, file_format)
        return rgba, {"flame_power": round(float(heat.sum(dtype=np.float64)), 6),
                      "luminance": round(float((emission @ lum).sum(dtype=np.float64)), 6)}

    bits = {"exr": "half", "png8": "uint8", "png16": "uint16"}[file_format]
    options = {} if file_format == "exr" else {"straight_alpha": True, "colorspace": "sRGB"}
    manifest = flame_manifest(params, file_format)
    if auto_size is not None:
        manifest["auto_size"] = auto_size
    return FrameBake(out_dir, first, last, pattern, compute, manifest,
                     bits=bits, only=only, resume=resume, write_options=options)


def bake_flame(params: FlameParams, out_dir: str | os.PathLike, first: int, last: int, file_format: str = "exr",
               progress: Progress | None = None, should_cancel: Callable[[], bool] | None = None,
               only: tuple[int, int] | None = None, resume: bool = True, commit: bool = True) -> dict | None:
    """Bake flame frames ``first..last`` of ``params`` into ``out_dir``; returns the manifest (None while frames
    of other chunks are still missing)."""
    fb = flame_frame_bake(params, out_dir, first, last, file_format, only=only, resume=resume)
    return fb.run(progress, should_cancel, commit=commit)
