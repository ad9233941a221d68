"""What a picture can show of a map's error: the display's step through the view transform, and the render's noise.

Auto Size (:mod:`.autosize`) bakes the smallest map whose lookup error the picture cannot show. A lit surface's
pixel is the surface's scene-linear light L (the light's mean radiance puts it at ``level``; a direction of the
map that is r times the mean puts it at r * level) turned into a display value D(L) by the view transform
(exposure, look and gamma included). A lookup error moves L, and the picture shows it only where it moves D:

1. **The display step.** An 8-bit picture has steps of 1/255 in display-referred values; a change of D under
   half a step mostly rounds to the same value. The error is measured in D itself, direction by direction,
   so the view transform's slope at each direction's level counts (steep near mid-grey in Filmic and AgX,
   flat in their shoulders, clipped above 1 in Standard).
2. **The render's noise.** A pixel's value scatters by a relative ``noise`` from seed to seed; an error under
   that moves the pixel less than its own noise does (measured for Cycles below, credited up to MAX_NOISE).

A direction's allowed display error is the larger of the two; :meth:`Sight.excess` is the largest ratio of the
lookup's display error to it over the sampled directions (<= 1: nothing shows).

Model, stated:

- Luminance stands for the colour (a lookup error changes the heat, so the hue barely moves).
- The lit surfaces span a range of levels (distance, incidence), and albedo and other lights are not known:
  :meth:`Sight.levels` checks every whole stop from LEVEL_STOPS under the dimmest lit surface to LEVEL_STOPS
  over the brightest and keeps the worst, and without an estimate a sweep around mid-grey.
- Other lights on the same surface are ignored: a light's error relative to its own light is at least its
  error relative to the surface's.

References: IEC 61966-2-1:1999 (sRGB transfer function, the Standard view transform). The noise constants were
fitted to the campfire sample (``sample_blends/campfire.blend``) and are re-measured by
``benchmarks/bench_tolerance.py --noise``; docs/design.md tabulates the data.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import validate
from .errors import ParameterError

__all__ = ["ViewCurve", "Sight", "render_noise", "srgb_encode", "CYCLES_NOISE", "CYCLES_DENOISED_NOISE",
           "MAX_NOISE", "LEVEL_STOPS", "MID_GREY"]

#: Relative per-pixel noise of a Cycles render times sqrt(samples): the median over lit 8x8-pixel blocks of the
#: campfire sample, two seeds, 16 samples (64 samples gave 0.89: the smaller is kept). bench_tolerance.py --noise
CYCLES_NOISE = 0.66
#: The same after OpenImageDenoise, times samples^(1/4) (its residual falls slower than 1/sqrt(samples)):
#: 0.049 at 16 and 0.050 at 64 samples. bench_tolerance.py --noise
CYCLES_DENOISED_NOISE = 0.049
#: Noise is credited up to this relative level: a smooth map error larger than a tenth of the light would show
#: as a pattern through any grain (the eye averages grain over an area, not a pattern).
MAX_NOISE = 0.1
#: The lit surfaces' levels are checked this many stops beyond either end (albedo and other lights are not known).
LEVEL_STOPS = 2
#: Scene-linear mid-grey, the centre of the sweep when the level is unknown.
MID_GREY = 0.18
#: Directions :meth:`Sight.excess` checks first (those whose error could show most).
_FIRST = 1024


def srgb_encode(linear: ArrayLike) -> NDArray[np.float64]:
    """The sRGB transfer function (IEC 61966-2-1), clipped to [0, 1]: Blender's Standard view transform.

    >>> [round(float(v), 4) for v in srgb_encode([0.0, 0.0031308, 0.18, 1.0, 4.0])]
    [0.0, 0.0404, 0.4614, 1.0, 1.0]
    """
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


@dataclasses.dataclass(frozen=True)
class ViewCurve:
    """A view transform as display-referred value against scene-linear light (grey), sampled: ``linear`` rising
    and positive, ``display`` in [0, 1] and never falling. Between samples it is interpolated in log light;
    below the first sample it falls linearly to 0, above the last it holds.

    >>> curve = ViewCurve.standard()
    >>> round(float(curve(0.18)), 4), round(curve.log_slope(0.18), 3)
    (0.4614, 0.215)
    """

    name: str
    linear: tuple[float, ...]
    display: tuple[float, ...]

    def __post_init__(self):
        lin = np.asarray(self.linear, dtype=np.float64)
        disp = np.asarray(self.display, dtype=np.float64)
        if lin.ndim != 1 or lin.shape != disp.shape or lin.size < 8:
            raise ParameterError(f"a view curve needs two equal lists of at least 8 samples, got "
                                 f"{lin.shape} and {disp.shape}")
        if not (np.isfinite(lin).all() and np.isfinite(disp).all()):
            raise ParameterError("a view curve's samples must be finite")
        if lin[0] <= 0.0 or np.any(np.diff(lin) <= 0.0):
            raise ParameterError("a view curve's linear samples must be positive and rising")
        if disp.min() < -1e-6 or disp.max() > 1.0 + 1e-6 or np.any(np.diff(disp) < -1e-3):
            raise ParameterError("a view curve's display values must lie in [0, 1] and never fall by more "
                                 "than 0.001 (measure it again, with 16-bit output)")
        object.__setattr__(self, "linear", tuple(float(v) for v in lin))
        object.__setattr__(self, "display", tuple(float(v) for v in np.clip(disp, 0.0, 1.0)))

    @classmethod
    def standard(cls, samples: int = 256) -> ViewCurve:
        """Blender's Standard view transform (sRGB) at exposure 0, analytically."""
        lin = np.unique(np.concatenate([np.geomspace(1e-5, 16.0, samples), [0.0031308, 1.0]]))  # with the kinks
        return cls("Standard", tuple(lin), tuple(srgb_encode(lin)))

    def __call__(self, linear: ArrayLike) -> NDArray[np.float64]:
        """Display value of scene-linear ``linear`` (any shape; negative counts as 0)."""
        x = np.maximum(np.asarray(linear, dtype=np.float64), 0.0)
        lin, disp = np.asarray(self.linear), np.asarray(self.display)
        inside = np.interp(np.log(np.maximum(x, lin[0])), np.log(lin), disp)
        return np.where(x < lin[0], disp[0] * x / lin[0], inside)

    @functools.cached_property
    def max_log_slope(self) -> float:
        """The steepest dD / d(ln L) anywhere on the curve (it is linear in ln L between samples, and D itself
        below the first sample)."""
        lin, disp = np.log(np.asarray(self.linear)), np.asarray(self.display)
        return float(max(disp[0], (np.diff(disp) / np.diff(lin)).max()))

    def log_slope(self, linear: float) -> float:
        """dD / d(ln L) at ``linear``: the display change per relative change of light (0.1 stop either side)."""
        x = validate.finite("light level", linear, 0.0, lo_open=True)
        h = 0.05 * math.log(2.0)
        return float((self(x * math.exp(h)) - self(x * math.exp(-h)))[()] / (2.0 * h))


def render_noise(renderer: str, samples: int, denoise: bool = False,
                 adaptive_threshold: float = 0.0) -> tuple[float, str]:
    """Relative per-pixel noise of a render, and how it was estimated.

    ``renderer``: "cycles" (CYCLES_NOISE / sqrt(samples); denoised CYCLES_DENOISED_NOISE / samples^(1/4); an
    adaptive-sampling threshold above that is a floor of the raw noise, as pixels stop sampling there) or
    anything else (0: not modelled, the display step decides; EEVEE converges without grain that scales
    simply with its samples). Capped at MAX_NOISE.

    >>> render_noise("cycles", 16)[0], round(render_noise("cycles", 16, denoise=True)[0], 4)
    (0.1, 0.0245)
    >>> render_noise("eevee", 64)[0]
    0.0
    """
    samples = validate.integer("render samples", samples, 1)
    adaptive_threshold = validate.finite("noise threshold", adaptive_threshold, 0.0, 1.0)
    if renderer != "cycles":
        return 0.0, f"{renderer}: render noise not modelled, the display step decides"
    if denoise:
        sigma = CYCLES_DENOISED_NOISE / samples ** 0.25
        how = f"Cycles, {samples} samples, denoised: about {100 * sigma:.2g}% a pixel"
    else:
        sigma = CYCLES_NOISE / math.sqrt(samples)
        how = f"Cycles, {samples} samples: about {100 * sigma:.2g}% a pixel"
        if adaptive_threshold > sigma:
            sigma = adaptive_threshold
            how = f"Cycles, adaptive sampling stops at noise {adaptive_threshold:g}"
    if sigma > MAX_NOISE:
        sigma = MAX_NOISE
        how += f" (credited up to {MAX_NOISE:g})"
    return sigma, how


@dataclasses.dataclass(frozen=True)
class Sight:
    """What the picture can show of one light's map: the view ``curve`` (exposure included), the scene-linear
    ``level`` of a typical lit surface under the light's mean radiance (None: unknown) and ``span``, the levels
    of the dimmest and brightest lit surfaces (None: ``level`` alone), the render's relative pixel ``noise``,
    the output's ``bits`` and ``about``, a dict saying how each was found (for the manifest).

    >>> import numpy as np
    >>> sight = Sight(ViewCurve.standard(), level=0.18)
    >>> ref = np.ones(4)
    >>> ratio, where = sight.excess(ref, ref * 1.004)   # 0.4 % too bright everywhere
    >>> round(ratio, 2), where["level"], where["bound"]   # worst two stops over: 0.78 of half a step
    (0.78, 0.72, 'display step')
    """

    curve: ViewCurve
    level: float | None = None
    span: tuple[float, float] | None = None
    noise: float = 0.0
    bits: int = 8
    about: dict = dataclasses.field(default_factory=dict, compare=False)

    def __post_init__(self):
        if self.level is not None:
            object.__setattr__(self, "level", validate.finite("light level", self.level, 0.0, 1e6, lo_open=True))
        if self.span is not None:
            if self.level is None or len(self.span) != 2:
                raise ParameterError("a span of levels needs a level, and is (dimmest, brightest)")
            lo, hi = (validate.finite("light level", v, 0.0, 1e6, lo_open=True) for v in self.span)
            if not lo <= self.level <= hi:
                raise ParameterError(f"the level {self.level:g} must lie within its span {lo:g}-{hi:g}")
            object.__setattr__(self, "span", (lo, hi))
        object.__setattr__(self, "noise", validate.finite("render noise", self.noise, 0.0, MAX_NOISE))
        object.__setattr__(self, "bits", validate.integer("display bits", self.bits, 1, 16))

    @property
    def half_step(self) -> float:
        """Half a display step, in display-referred values."""
        return 0.5 / (2 ** self.bits - 1)

    def levels(self) -> NDArray[np.float64]:
        """The levels checked, in whole stops from ``level``: from LEVEL_STOPS under the span's dimmest to
        LEVEL_STOPS over its brightest (at most 24 stops either side), or without a level 8 stops under to 4
        over mid-grey."""
        if self.level is None:
            return MID_GREY * 2.0 ** np.arange(-8, 5)
        lo, hi = self.span or (self.level, self.level)
        under = min(24, math.ceil(math.log2(self.level / lo) - 1e-9) + LEVEL_STOPS)
        over = min(24, math.ceil(math.log2(hi / self.level) - 1e-9) + LEVEL_STOPS)
        return self.level * 2.0 ** np.arange(-under, over + 1)

    def excess(self, ref: ArrayLike, look: ArrayLike) -> tuple[float, dict]:
        """Largest ratio of the display error to what may show, over directions and :meth:`levels`.

        ``ref``: the exact map's luminance at sampled directions; ``look``: the lookup's there. A surface at
        level L under the map's mean sits at L * ref / mean(ref). Returns (ratio, where), where ``where``
        says at the worst point: the level, the display error in output steps, and which bound applied
        ("display step" or "render noise")."""
        ref = np.asarray(ref, dtype=np.float64)
        look = np.asarray(look, dtype=np.float64)
        if ref.shape != look.shape or ref.size == 0:
            raise ParameterError(f"reference and lookup must have the same non-empty shape, got {ref.shape} "
                                 f"and {look.shape}")
        mean = float(ref.mean())
        best = (0.0, {"level": None, "display_error_steps": 0.0, "bound": "display step"})
        if not mean > 0.0:
            return best
        # No direction's ratio can exceed max_log_slope |ln(look / ref)| / half_step at any level: check the
        # directions in the order of that bound, the first _FIRST of them, then all if any other could be worse.
        tiny = 1e-30 * mean
        bound = self.curve.max_log_slope * np.abs(np.log(np.maximum(look, tiny) / np.maximum(ref, tiny)))
        bound /= self.half_step
        order = np.argsort(-bound, kind="stable")
        best = self._excess(ref[order[:_FIRST]], look[order[:_FIRST]], mean, best)
        if ref.size > _FIRST and bound[order[_FIRST]] > best[0]:
            best = self._excess(ref[order[_FIRST:]], look[order[_FIRST:]], mean, best)
        return best

    def _excess(self, ref: NDArray, look: NDArray, mean: float, best: tuple[float, dict]) -> tuple[float, dict]:
        step = 2.0 * self.half_step
        for level in self.levels():
            g = level / mean
            d_ref = self.curve(g * ref)
            err = np.abs(self.curve(g * look) - d_ref)
            grain = np.abs(self.curve(g * ref * (1.0 + self.noise)) - d_ref)
            allowed = np.maximum(self.half_step, grain)
            ratio = err / allowed
            i = int(np.argmax(ratio))
            if ratio[i] > best[0]:
                best = (float(ratio[i]), {"level": float(level), "display_error_steps": float(err[i] / step),
                                          "bound": "render noise" if grain[i] > self.half_step else
                                          "display step"})
        return best

    def describe(self) -> dict:
        """The model's inputs, for the manifest."""
        out = {"view": self.curve.name, "bits": self.bits, "half_step": round(self.half_step, 8),
               "level": None if self.level is None else round(self.level, 6),
               "span": None if self.span is None else [round(v, 6) for v in self.span],
               "levels_checked": [round(float(v), 6) for v in self.levels()], "noise": round(self.noise, 6)}
        out.update(self.about)
        return out
