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

import dataclasses
import functools
import math
import os
from dataclasses import dataclass
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from . import lbm as _lbm
from . import naming
from . import validate
from .params import ParamsMixin
from .params import _p as _param
from .bake import FrameBake, Progress
from .blackbody import LUMINANCE_REC709, BlackbodyTable
from .errors import ParameterError
from .imageio import HALF_MAX
from .perlin import splitmix64 as _splitmix64  # the engine's one splitmix64, for ints and uint64 arrays

__all__ = ["FlameParams", "MODELS", "FILE_FORMATS", "CLASSIC_RISE", "HALF_MAX", "MAX_BYTES", "ClassicFire",
           "LbmFire", "FlameSequence", "flame_rgba", "srgb_encode", "flame_manifest", "flame_frame_bake",
           "bake_flame", "hash_uniform", "scaled", "edge_window"]

MODELS = ("classic", "lbm")
FILE_FORMATS = ("exr", "png8", "png16")
#: Listing 1 moves heat up by 3/4 cell per step: the four samples sit at dy = -1, +1, +1, +2 below the cell.
CLASSIC_RISE = 0.75
#: Fraction of the free-fall bound at which the LBM flame front rises (measured at the defaults, 128 x 256:
#: the starting plume's cap climbs at 0.04 px/step); only used to size the warm-up.
LBM_RISE_FRACTION = 0.2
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


# The one field helper of the parameter dataclasses (params._p); a flame field is read by both models unless
# it names its own.
_p = functools.partial(_param, models=MODELS)


@dataclass(frozen=True)
class FlameParams(ParamsMixin):
    """Everything that decides a flame sprite bake's pixels (paper section 5.6).

    Lengths are in pixels of the output image (one lattice cell per pixel); ``models`` in a field's metadata
    says which model reads it.
    """

    model: str = _p("classic", "Simulation: 'classic' is the paper's lattice fire (Listing 1, fast, soft "
                               "flames); 'lbm' is a lattice-Boltzmann flow with buoyancy (slower, curling "
                               "tongues and eddies)", choices=MODELS)
    width: int = _p(128, "Sprite width in pixels", 8, 4096, (32, 1024), "px")
    height: int = _p(256, "Sprite height in pixels; flames rise toward the top of the image", 8, 4096,
                     (32, 2048), "px")
    seed: int = _p(0, "Random seed of the source jitter. Flames with different seeds flicker independently",
                   0, 2 ** 31 - 1)
    start_frame: int = _p(1, "Frame that shows the flame right after the warm-up; later frames follow it",
                          0, 1_048_574, (0, 1000))
    warmup: float = _p(2.0, "Warm-up before the start frame, in rise times (the steps heat needs to rise "
                            "through the image), so the first frame already shows a developed flame",
                       0.0, 100.0, (0.5, 5.0))
    steps_per_frame: int = _p(2, "Classic model: simulation steps between frames. More steps make the "
                                 "flame move faster", 1, 10000, (1, 8), models=("classic",))
    lbm_steps_per_frame: int = _p(24, "LBM model: simulation steps between frames. More steps make the "
                                      "flame move faster", 1, 100000, (4, 100), models=("lbm",))
    loop: bool = _p(False, "Make the sequence a seamless loop of loop_frames frames (frame numbers wrap "
                           "around), cross-fading loop_blend frames at the seam")
    loop_frames: int = _p(48, "Length of the loop in frames", 2, 100000, (12, 250))
    loop_blend: int = _p(12, "Frames cross-faded at the loop seam; more hides the seam better but shows "
                             "a double flame for longer", 1, 99999, (4, 24))
    source_x: float = _p(0.5, "Horizontal position of the heat source, as a fraction of the width "
                              "(0 left edge, 1 right edge)", 0.0, 1.0)
    source_y: float = _p(0.08, "Height of the heat source above the bottom edge, as a fraction of the "
                               "height", 0.0, 1.0, (0.0, 0.3))
    radius: float = _p(10.0, "Radius of the heat source circle", 0.5, 4096.0, (2.0, 64.0), "px")
    turbulence: float = _p(4.0, "Radius within which the source centre jumps every step; larger values "
                                "give a more turbulent flame (paper Figure 10)", 0.0, 4096.0, (0.0, 32.0), "px")
    sway: float = _p(8.0, "How far the source wanders from side to side, smoothly, on top of its per-step "
                          "jitter: the tongues lean and curl instead of standing still. 0 is Listing 1 as "
                          "written (white jitter only, a nearly steady flame)", 0.0, 4096.0, (0.0, 32.0), "px")
    sway_period: float = _p(20.0, "Frames between the sway's turns; longer is a calmer, slower sway", 0.5, 1.0e5,
                            (2.0, 100.0), "frames")
    falloff_noise: float = _p(0.0, "Noise in the source falloff (paper Figure 11, right): 0 is the smooth "
                                   "radial falloff, 1 breaks it into speckles for a rougher flame", 0.0, 1.0)
    heat: float = _p(0.5, "Classic model: heat added per step at the source centre (Listing 1 'heat')",
                     0.0, 64.0, (0.05, 4.0), models=("classic",))
    life: float = _p(0.985, "Classic model: fraction of heat kept per step (Listing 1 'life'); higher "
                            "values give taller flames", 0.0, 1.0, (0.95, 1.0), models=("classic",))
    lbm_tau: float = _p(0.505, "LBM model: relaxation time; closer to 0.5 means lower viscosity and "
                              "livelier eddies", _lbm.TAU_MIN, 2.0, (0.501, 0.8), models=("lbm",))
    lbm_speed: float = _p(0.2, "LBM model: buoyancy as the speed a fully hot parcel would reach rising "
                               "through the domain, in pixels per step (at most 0.2, Mach 0.35)",
                          0.0, _lbm.U_MAX, (0.02, 0.2), "px/step", lo_open=True, models=("lbm",))
    lbm_smagorinsky: float = _p(0.12, "LBM model: Smagorinsky constant of the eddy viscosity that keeps "
                                      "violent flows stable (0 switches it off)", 0.0, 0.5, (0.0, 0.2),
                                models=("lbm",))
    lbm_diffusivity: float = _p(0.002, "LBM model: heat diffusivity; higher blurs the flame",
                                _lbm.KAPPA_MIN, 1.0, (0.001, 0.05), "px^2/step", models=("lbm",))
    lbm_cooling: float = _p(0.001, "LBM model: Newtonian cooling per step: each step multiplies the "
                                   "temperature by 1 - k, so (1 - k)^t after t steps, a little below "
                                   "exp(-k t) (0.5 % after 100 steps at k = 0.01); higher gives shorter flames",
                            0.0, 0.5, (0.0, 0.02), "1/step", models=("lbm",))
    lbm_source_rate: float = _p(0.5, "LBM model: how strongly the source heats the gas under it per step "
                                     "(1 sets it to full heat)", 0.0, 1.0, models=("lbm",))
    t_min: float = _p(1000.0, "Colour temperature of heat 0, in kelvin", 1.0, 1.0e5, (800.0, 3000.0), "K")
    t_max: float = _p(2000.0, "Colour temperature of heat 1, in kelvin", 1.0, 1.0e5, (800.0, 6500.0), "K")
    intensity: float = _p(1.0, "Luminance of the hottest pixels (heat 1)", 0.0, 1000.0, (0.1, 10.0))
    gamma: float = _p(1.5, "Shape of the heat-to-brightness curve intensity * heat^gamma; above 1 keeps the "
                           "cool edges dim", 0.05, 10.0, (0.5, 4.0))
    alpha_gain: float = _p(2.0, "Opacity per unit heat, alpha = min(1, alpha_gain * heat); 0 gives a "
                                "purely additive sprite", 0.0, 1000.0, (0.0, 10.0))
    design_width: int = _p(128, "Width of the sprite the flame's lengths (radius, turbulence, sway, margin), "
                                "steps and rates are given at. A sprite of another size shows the same flame "
                                "scaled to fit it, so it is never cut by its sprite. 0 (with design_height 0): "
                                "lengths are in this sprite's pixels", 0, 4096, (0, 1024), "px")
    design_height: int = _p(256, "Height of the sprite the flame's lengths, steps and rates are given at (see "
                                 "design_width)", 0, 4096, (0, 2048), "px")
    edge_fade: float = _p(0.06, "Band along the sprite's border, as a fraction of its smaller side, over which "
                                "whatever of the flame reaches the border fades out smoothly, so no edge is ever "
                                "cut (0: off)", 0.0, 0.5, (0.0, 0.1))
    margin: int = _p(16, "Simulated pixels beyond the left, right and top edges, so flames that reach an "
                         "edge leave the image instead of piling up or draining at it (the LBM model uses at "
                         "least 16)", 0, 4096, (0, 64), "px")

    _kind = "flame"

    def __post_init__(self):
        self._validate_fields()
        if self.t_min > self.t_max:
            raise ParameterError(f"t_min ({self.t_min:g} K) is above t_max ({self.t_max:g} K); swap them")
        if self.loop_blend >= self.loop_frames:
            raise ParameterError(f"loop_blend ({self.loop_blend}) must be smaller than loop_frames "
                                 f"({self.loop_frames}); lower the blend or lengthen the loop")
        if (self.design_width == 0) != (self.design_height == 0):
            raise ParameterError(f"design size {self.design_width} x {self.design_height}: give both or neither "
                                 f"(0 x 0: lengths in the sprite's own pixels)")
        w, h = self.design_size
        if self.radius > max(w, h):
            raise ParameterError(f"radius ({self.radius:g} px) is larger than the image ({w} x {h}); lower it")

    @property
    def design_size(self) -> tuple[int, int]:
        """(width, height) the lengths are given at: the design size, or the sprite's own."""
        return (self.design_width, self.design_height) if self.design_width else (self.width, self.height)

    @property
    def fit_scale(self) -> float:
        """How much larger a lattice cell of the design is than one of this sprite is small: the design scaled
        by this fits the sprite (the smaller of the two ratios, so the flame fits both ways)."""
        w, h = self.design_size
        return min(self.width / w, self.height / h)

    def resolved(self) -> "FlameParams":
        """The same flame with every length in this sprite's pixels (design 0 x 0): the design scaled by
        :attr:`fit_scale` (:func:`scaled`). Unchanged if the design is the sprite's own size."""
        if not self.design_width:
            return self
        if self.design_size == (self.width, self.height):
            return dataclasses.replace(self, design_width=0, design_height=0)
        return scaled(self, self.fit_scale, self.width, self.height, clamp=True)

    @property
    def frame_steps(self) -> int:
        """Simulation steps per frame of this model."""
        return self.steps_per_frame if self.model == "classic" else self.lbm_steps_per_frame

    @property
    def rise_speed(self) -> float:
        """How fast heat rises, pixels per step (classic: exactly 3/4; lbm: an estimate)."""
        return CLASSIC_RISE if self.model == "classic" else LBM_RISE_FRACTION * self.lbm_speed

    @property
    def warmup_steps(self) -> int:
        return int(math.ceil(self.warmup * self.height / self.rise_speed - 1e-9))


def _steps(design: int, k: float, up: bool = False) -> int:
    if up:
        return max(1, int(math.ceil(design * k - 1e-9)))
    return max(1, int(math.floor(design * k + 0.5)))  # half up (round() would take 4.5 to 4)


def scaled(p: FlameParams, k: float, width: int, height: int, clamp: bool = False) -> FlameParams | None:
    """The flame ``p`` (lengths in the pixels of ``p.design_size``) on a lattice k times finer, on a sprite
    ``width`` x ``height``, with every length in that sprite's pixels (design 0 x 0); ``ldrm_addon.flame_size``
    says what scales how and why. Where an LBM coefficient would leave the solver's stable range the result is
    None, or with ``clamp`` the coefficient is held at the limit (a slightly more viscous flame)."""
    changes = {"width": width, "height": height, "design_width": 0, "design_height": 0,
               "radius": max(0.5, p.radius * k), "turbulence": p.turbulence * k, "sway": p.sway * k,
               "margin": int(math.ceil(p.margin * k - 1e-9))}
    if p.model == "classic":
        changes.update(steps_per_frame=_steps(p.steps_per_frame, k), life=p.life ** (1.0 / k))
    else:
        # Steps round up, so the lattice speed, which absorbs the rounding, only ever falls (the default
        # lbm_speed is already the solver's maximum).
        s = _steps(p.lbm_steps_per_frame, k, up=True)
        r = p.lbm_steps_per_frame / s            # new steps per old step, inverted: dt' / dt
        speed = p.lbm_speed * k * r              # u dt / dx, in cells per step
        coeff = k * k * r                        # nu dt / dx^2
        tau = 0.5 + (p.lbm_tau - 0.5) * coeff
        if tau < _lbm.TAU_MIN or speed > _lbm.U_MAX:
            if not clamp:
                return None
            tau, speed = max(tau, _lbm.TAU_MIN), min(speed, _lbm.U_MAX)
        # the heat diffusivity is held at the solver's smallest where it would fall below (a coarse lattice
        # is then slightly more diffusive than its design; the flow's own mixing dominates there anyway)
        changes.update(lbm_steps_per_frame=s, lbm_speed=speed, lbm_tau=tau,
                       lbm_diffusivity=max(_lbm.KAPPA_MIN, p.lbm_diffusivity * coeff),
                       lbm_cooling=1.0 - (1.0 - p.lbm_cooling) ** r,
                       lbm_source_rate=1.0 - (1.0 - p.lbm_source_rate) ** r)
    return dataclasses.replace(p, **changes)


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
