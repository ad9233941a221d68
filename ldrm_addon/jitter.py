"""Dancing shadows (paper, section 5.2): a Perlin-noise offset added to the light's rest position over time.

"Perlin noise is used once again to compute a time-varying offset which we add to the original position of the
light." Each axis samples the 4D noise along its own line in time, far from the others, so the three offsets are
independent. The fBm is divided by its bound :data:`~.perlin.NOISE4_BOUND` (1.5366; the noise's own maximum over a
lattice cell, see the perlin module), so each axis's offset never exceeds ``amplitude``: a smooth wander whose
typical excursion (one standard deviation) is about 0.14 of it (measured over 1e5 frames). (Earlier builds used the
fBm as is, on the belief that it stays within +-1.1; it reaches at least 1.25, so offsets could exceed the
amplitude.)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import validate
from .perlin import NOISE4_BOUND, ImprovedNoise

__all__ = ["shadow_offsets"]

_AXIS_POINTS = np.array([[11.5, 3.25, 7.75], [-23.25, 17.5, 1.25], [5.75, -29.5, 13.5]])
_OCTAVES = 2


def shadow_offsets(frames: ArrayLike, fps: float, amplitude: float, speed: float, seed: int = 0) -> NDArray:
    """Offsets (len(frames), 3) in the light's units (float64) for Blender frame numbers ``frames``, each
    within [-amplitude, amplitude].

    >>> shadow_offsets([1, 2], 24.0, 0.0, 2.0).tolist()
    [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    """
    fps = validate.finite("fps", fps, 0.0, None, lo_open=True)
    amplitude = validate.finite("shadow jitter amplitude", amplitude, 0.0, 1e6)
    speed = validate.finite("shadow jitter speed", speed, 0.0, 1e4)
    validate.integer("seed", seed, 0, 2 ** 63 - 1)
    f = np.asarray(frames, dtype=np.float64)
    if not np.all(np.isfinite(f)):
        raise validate.ParameterError("frames must be finite numbers")
    w = f / fps * speed
    noise = ImprovedNoise(seed)
    out = np.empty(f.shape + (3,), dtype=np.float64)
    for axis, (x, y, z) in enumerate(_AXIS_POINTS):
        out[..., axis] = noise.fbm4(x, y, z, w, octaves=_OCTAVES)
    return (amplitude / NOISE4_BOUND) * out
