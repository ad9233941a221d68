"""Small input checks shared by the engine. They raise :class:`ParameterError` with a message that names the
parameter, the value received and what is allowed."""

from __future__ import annotations

import math
from numbers import Integral, Real

from .errors import ParameterError


def finite(name: str, value, lo: float | None = None, hi: float | None = None,
           lo_open: bool = False) -> float:
    """Return ``value`` as a float after checking that it is a finite real number within ``[lo, hi]``."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f"{name} must be a finite number, got {v!r}; set a finite value")
    if lo is not None and (v <= lo if lo_open else v < lo):
        rel = ">" if lo_open else ">="
        raise ParameterError(f"{name} must be {rel} {lo:g}, got {v:g}")
    if hi is not None and v > hi:
        raise ParameterError(f"{name} must be <= {hi:g}, got {v:g}")
    return v


def integer(name: str, value, lo: int | None = None, hi: int | None = None) -> int:
    """Return ``value`` as an int after checking that it is an integer within ``[lo, hi]``."""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, Real) and not isinstance(value, Integral):
        fv = float(value)
        if not math.isfinite(fv) or fv != int(fv):
            raise ParameterError(f"{name} must be a whole number, got {value!r}")
        value = int(fv)
    if not isinstance(value, Integral):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    v = int(value)
    if lo is not None and v < lo:
        raise ParameterError(f"{name} must be >= {lo}, got {v}")
    if hi is not None and v > hi:
        raise ParameterError(f"{name} must be <= {hi}, got {v}")
    return v


def frame_range(first, last) -> tuple[int, int]:
    """Check a closed frame range ``first..last`` (Blender frame numbers, first <= last)."""
    a = integer("first frame", first, -1_048_574, 1_048_574)
    b = integer("last frame", last, -1_048_574, 1_048_574)
    if b < a:
        raise ParameterError(f"the frame range {a}-{b} is reversed; give the first frame first, e.g. {b}-{a}")
    return a, b


def parse_frame_range(text: str) -> tuple[int, int]:
    """Parse ``"A-B"`` or ``"A"`` (negative frames allowed: ``"-5--1"``) into ``(A, B)``."""
    s = str(text).strip()
    import re
    m = re.fullmatch(r"(-?\d+)(?:\s*(?:-|\.\.|:)\s*(-?\d+))?", s)
    if not m:
        raise ParameterError(f"frames must look like 'A-B' or 'A' (e.g. 1-250), got {text!r}")
    a = int(m.group(1))
    b = int(m.group(2)) if m.group(2) is not None else a
    return frame_range(a, b)
