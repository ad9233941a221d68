"""Blackbody (Planckian) colours: the heat -> colour look-up table of the fire flicker.

The paper (Local Dynamic Radiance Maps, Sec. 5.2, Fig. 7) colours heat values in [0, 1] by mapping them
linearly to a colour temperature and reading a blackbody colour table. This module builds that table from
first principles: Planck's law, integrated against the CIE 1931 2-degree colour-matching functions, then
converted to linear Rec. 709 primaries and normalised to unit luminance (brightness is the light's
intensity, not the colour's).

Cool colours and the gamut. Below about 1900 K the Planckian locus leaves the Rec. 709 triangle: the exact colour
has a negative blue (and below about 890 K a negative green too), which a light cannot emit. The default mapping,
``gamut="hue"``, keeps the colour's CIELAB lightness and hue angle (white: D65) and lowers its chroma just until
every channel is >= 0; blue stays 0 where the exact colour's is negative, so a fire's red never turns pink. Where
that is further from the exact colour in CIEDE2000 than a per-channel clip, max(rgb, 0) (what Blender's own
Blackbody node does), the colour moves along the gamut's red-green edge toward the CIEDE2000-nearest point of
that edge just far enough to match the clip: this happens only between 446 and 720 K (hue shift <= 3.1 degrees)
and keeps the colour continuous in temperature. Below 440 K the locus's hue (38.8 degrees at the 830 nm limit)
lies beyond the red primary's (40.0): the result is then the red primary. CIEDE2000 to the exact colour, all at
luminance 1 (the values are colour-science 0.4.7's, tabulated in ``tests/engine/test_blackbody.py``):

    ================  ======  ======  ======  ======  ======
    T (K)               800    1000    1200    1500    1900
    ================  ======  ======  ======  ======  ======
    add white          16.58   10.77    8.42    4.61   0.004
    per-channel clip    9.97   12.32   10.05    5.80   0.005
    ``"hue"``           8.81    8.07    6.45    3.74   0.004
    ================  ======  ======  ======  ======  ======

"add white" is ``gamut="clip"``: it moves the colour straight toward D65 in xy, which keeps the dominant
wavelength but loses much more purity, and adds blue below 890 K (the green channel binds first there). The
per-channel clip keeps red and green and so turns the hue toward yellow. Minimising CIEDE2000 along the edge
everywhere would gain a further 0.1-0.5 (800-1500 K) at the price of a hue shift of up to 3 degrees; the default
keeps the hue where the guarantee allows instead.

References
----------
- CIE 15:2004, *Colorimetry*, 3rd ed.: Planck's law and the CIE 1931 standard observer. The table used here,
  ``data/cie1931_2deg_cmf.csv`` (360-830 nm at 1 nm), comes from the CIE 15:2004 tables via the CVRL
  database (cvrl.org), with the values as distributed in colour-science 0.4.7.
- CODATA 2018 / SI 2019: exact values of h, c and k_B.
- ITU-R BT.709-6 primaries and IEC 61966-2-1:1999 (sRGB) D65 white point x = 0.3127, y = 0.3290.
- colour-science, ``colour/colorimetry/blackbody.py``: style, and the expm1 form of Planck's law.
- CIE 15:2004, Sec. 8.2.1: CIE 1976 L*a*b* (the hue-preserving gamut mapping); G. Sharma, W. Wu, E. Dalal,
  "The CIEDE2000 color-difference formula", Color Res. Appl. 30, 21 (2005): the measure it is judged by.
"""

from __future__ import annotations

import functools
import math
import pathlib

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from . import validate
from .errors import BakeIOError, ParameterError

__all__ = ["H_PLANCK", "C_LIGHT", "K_BOLTZMANN", "C1", "C2", "LUMINANCE_REC709", "D65_XY", "REC709_TO_XYZ",
           "XYZ_TO_REC709", "load_cmf", "planck", "blackbody_xyz", "blackbody_xy", "blackbody_rec709",
           "rgb_to_xy", "delta_e_2000", "BlackbodyTable"]

H_PLANCK = 6.62607015e-34  # J s, exact since the 2019 SI redefinition
C_LIGHT = 299792458.0  # m s^-1, exact
K_BOLTZMANN = 1.380649e-23  # J K^-1, exact

#: First radiation constant for spectral radiance, 2 h c^2 = 1.191042972e-16 W m^2 sr^-1.
C1 = 2.0 * H_PLANCK * C_LIGHT**2
#: Second radiation constant h c / k_B in m K. The exact quotient is 1.438776877e-2; the 8-digit value is the
#: one the project's reference chromaticities were measured with (relative difference 1.6e-8, invisible).
C2 = 1.4387769e-2

#: Rec. 709 luma weights (the Y row of the Rec. 709 -> XYZ matrix, rounded as BT.709 publishes it).
LUMINANCE_REC709 = np.array([0.2126, 0.7152, 0.0722])
D65_XY = np.array([0.3127, 0.3290])
REC709_PRIMARIES_XY = np.array([[0.640, 0.330], [0.300, 0.600], [0.150, 0.060]])

_CMF_FILE = pathlib.Path(__file__).with_name("data") / "cie1931_2deg_cmf.csv"
_CMF_HEADER = "wavelength_nm,xbar,ybar,zbar"
_GAMUTS = ("hue", "clip", "none")
_BISECTIONS = 64  # halvings of the chroma scale: past 2**-53 the bracket no longer changes
# blackbody_xyz clamps T into [_T_FLOOR, _T_CEIL]: beyond both ends the float64 result already equals the
# limit (all weight at 830 nm below ~0.028 K; Rayleigh-Jeans to the last bit above ~1e20 K), and the clamp
# keeps C2 / T from overflowing for tiny T.
_T_FLOOR = 1e-2
_T_CEIL = 1e30
_CHUNK = 2048  # temperatures per block: bounds the (block, 471) temporaries to ~8 MB each


def _rgb_to_xyz_matrix(primaries_xy: NDArray, white_xy: NDArray) -> NDArray:
    # Columns are the primaries' XYZ at Y = 1, scaled so that rgb = (1, 1, 1) gives the white with Y = 1.
    x, y = primaries_xy[:, 0], primaries_xy[:, 1]
    columns = np.stack([x / y, np.ones(3), (1.0 - x - y) / y])
    white = np.array([white_xy[0] / white_xy[1], 1.0, (1.0 - white_xy[0] - white_xy[1]) / white_xy[1]])
    return columns * np.linalg.solve(columns, white)


def _read_only(a: NDArray) -> NDArray:
    a.flags.writeable = False
    return a


#: Linear Rec. 709 -> XYZ, derived from the BT.709 primaries and the D65 white (0.3127, 0.3290) rather than
#: copied from the rounded IEC 61966-2-1 table, so that rgb = (1, 1, 1) is D65 to round-off (the gamut clip
#: moves colours toward exactly that point). It differs from the 7-digit IEC matrix by < 6e-4 per entry.
REC709_TO_XYZ = _read_only(_rgb_to_xyz_matrix(REC709_PRIMARIES_XY, D65_XY))
XYZ_TO_REC709 = _read_only(np.linalg.inv(REC709_TO_XYZ))
_WHITE_XYZ = _read_only(REC709_TO_XYZ.sum(axis=1))  # rgb (1, 1, 1): D65 at Y = 1, the CIELAB white
_read_only(LUMINANCE_REC709), _read_only(D65_XY), _read_only(REC709_PRIMARIES_XY)


@functools.lru_cache(maxsize=1)
def load_cmf() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """CIE 1931 2-degree colour-matching functions: wavelengths in nm, shape (471,), 360 to 830 in 1 nm
    steps, and x-bar, y-bar, z-bar, shape (471, 3). Both float64, cached and read-only."""
    try:
        lines = [ln for ln in _CMF_FILE.read_text(encoding="utf-8").splitlines()
                 if ln.strip() and not ln.lstrip().startswith("#")]
        if not lines or lines[0].replace(" ", "") != _CMF_HEADER:
            raise ValueError(f"the header must be {_CMF_HEADER!r}")
        table = np.loadtxt(lines, delimiter=",", comments="#", skiprows=1, dtype=np.float64, ndmin=2)
    except (OSError, ValueError) as exc:
        raise BakeIOError(f"cannot read the colour-matching functions {_CMF_FILE} ({exc}); "
                          "reinstall the add-on to restore the file") from exc
    if table.shape != (471, 4) or not np.array_equal(table[:, 0], np.arange(360.0, 831.0)):
        raise BakeIOError(f"{_CMF_FILE} must hold 360..830 nm at 1 nm (471 rows of 4 columns), got "
                          f"shape {table.shape}; reinstall the add-on to restore the file")
    return _read_only(table[:, 0].copy()), _read_only(table[:, 1:].copy())


def _as_float_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be a real number or an array of them, got {value!r:.80}") from exc


def _positive_finite(name: str, value: ArrayLike, unit: str) -> NDArray[np.float64]:
    a = _as_float_array(name, value)
    # Compare only finite entries: NaN comparisons are what we are guarding against.
    ok = np.greater(a, 0.0, out=np.zeros(a.shape, dtype=bool), where=np.isfinite(a))
    if not ok.all():
        bad = a[~ok]
        count = f" ({bad.size} of {a.size} values)" if a.size > 1 else ""
        raise ParameterError(f"{name} must be finite and > 0 {unit}, got {float(bad[0]):g}{count}")
    return a


def _check_gamut(gamut: str) -> str:
    if gamut not in _GAMUTS:
        raise ParameterError(f"gamut must be one of {', '.join(map(repr, _GAMUTS))}, got {gamut!r}")
    return gamut


def planck(wavelength_m: ArrayLike, temperature: ArrayLike) -> NDArray[np.float64]:
    """Spectral radiance of a blackbody, B(lambda, T) = C1 / lambda^5 / (exp(C2 / (lambda T)) - 1).

    Evaluated as ``C1 / lambda^5 * exp(-x) / -expm1(-x)`` with ``x = C2 / (lambda T)``: for large x this
    underflows gracefully to 0 instead of overflowing exp(x), and expm1 keeps full precision for small x
    (the Rayleigh-Jeans end). Finite, non-negative and free of floating-point warnings for T in [1, 1e5] K
    and any physical wavelength (1e-12 to 1e3 m).

    Parameters
    ----------
    wavelength_m : ArrayLike
        Wavelength in metres, finite and > 0.
    temperature : ArrayLike
        Temperature in kelvin, finite and > 0. Broadcast against ``wavelength_m``.

    Returns
    -------
    NDArray[float64]
        Spectral radiance in W sr^-1 m^-3 (W m^-2 sr^-1 per metre of wavelength).

    Examples
    --------
    >>> round(float(planck(555e-9, 5778.0)) / 1e13, 4)  # the Sun's photosphere, at the peak of V(lambda)
    2.5754
    """
    lam = _positive_finite("wavelength", wavelength_m, "m")
    t = _positive_finite("temperature", temperature, "K")
    try:
        lam, t = np.broadcast_arrays(lam, t)
    except ValueError as exc:
        raise ParameterError(f"wavelength shape {lam.shape} and temperature shape {t.shape} do not "
                             "broadcast; give arrays of matching or length-1 dimensions") from exc
    x = C2 / (lam * t)
    with np.errstate(under="ignore"):  # exp(-x) -> 0 is the correct Wien-tail limit, not an error
        return C1 / lam**5 * np.exp(-x) / -np.expm1(-x)


@functools.lru_cache(maxsize=1)
def _scaled_kernel() -> tuple[NDArray, NDArray, NDArray]:
    wl_nm, _ = load_cmf()
    lam = wl_nm * 1e-9
    lam_ref = lam[-1]
    # Planck at lambda divided by Planck at lambda_ref = 830 nm is
    #   (lam_ref / lam)^5 * exp(-C2/T * (1/lam - 1/lam_ref)) * expm1(-x_ref) / expm1(-x);
    # the exponent uses (lam_ref - lam) / (lam lam_ref), which has no cancellation, unlike x - x_ref.
    return lam, (lam_ref / lam) ** 5, (lam_ref - lam) / (lam * lam_ref)


def blackbody_xyz(temperature: ArrayLike) -> NDArray[np.float64]:
    """CIE 1931 XYZ tristimulus of a blackbody, normalised to Y = 1.

    The integral of Planck's law against the CMF is the plain sum over the 1 nm grid of the table (rectangle
    rule; the constant 1 nm step cancels in the normalisation). The spectrum is divided by its value at
    830 nm before summing, so the 830 nm term is exactly 1 and the sum never underflows: at 1 K the absolute
    radiance is 0 in float64 at every CMF wavelength, yet the normalised result is still exact wherever its
    terms are representable. As T -> 0 the weight concentrates at the long end and the colour tends to the
    830 nm row of the CMF normalised to Y = 1; below about 0.03 K float64 returns that limit exactly.

    Parameters
    ----------
    temperature : ArrayLike
        Temperature in kelvin, finite and > 0, any shape.

    Returns
    -------
    NDArray[float64], shape temperature.shape + (3,)

    Examples
    --------
    >>> blackbody_xyz(6500.0).round(4)
    array([0.9688, 1.    , 1.1212])
    """
    t = _positive_finite("temperature", temperature, "K")
    _, cmf = load_cmf()
    lam, pow5, inv_diff = _scaled_kernel()
    flat = np.clip(t, _T_FLOOR, _T_CEIL).reshape(-1, 1)
    xyz = np.empty((flat.shape[0], 3))
    # Terms that underflow are < 2**-1022 relative to the 830 nm term of 1: dropping them is exact.
    with np.errstate(under="ignore"):
        for start in range(0, flat.shape[0], _CHUNK):
            tt = flat[start:start + _CHUNK]
            x = C2 / (lam * tt)
            ratio = pow5 * np.exp(-(C2 / tt) * inv_diff) * (np.expm1(-x[:, -1:]) / np.expm1(-x))
            # A sum per colour-matching function instead of ``ratio @ cmf``: BLAS may pick another kernel (and
            # round differently) for another block length or alignment; the same temperatures give the same bytes.
            for k in range(3):
                xyz[start:start + _CHUNK, k] = (ratio * cmf[:, k]).sum(axis=1)
        xyz /= xyz[:, 1:2]  # a tiny Z at a few kelvin may underflow to 0: that is its value
    return xyz.reshape(t.shape + (3,))


def _xyz_to_xy(xyz: NDArray) -> NDArray[np.float64]:
    return xyz[..., :2] / xyz.sum(axis=-1, keepdims=True)


def blackbody_xy(temperature: ArrayLike) -> NDArray[np.float64]:
    """CIE 1931 chromaticity (x, y) of the Planckian locus, shape temperature.shape + (2,).

    Examples
    --------
    >>> blackbody_xy(2000.0).round(4)
    array([0.5267, 0.4133])
    """
    return _xyz_to_xy(blackbody_xyz(temperature))


_LAB_EPS = 6.0 / 29.0  # CIE 1976 L*a*b*: f(t) = t^(1/3) above _LAB_EPS^3, linear below


def _lab_f(t: NDArray) -> NDArray:
    return np.where(t > _LAB_EPS ** 3, np.cbrt(t), t / (3.0 * _LAB_EPS ** 2) + 4.0 / 29.0)


def _lab_f_inv(f: NDArray) -> NDArray:
    return np.where(f > _LAB_EPS, f * f * f, 3.0 * _LAB_EPS ** 2 * (f - 4.0 / 29.0))


def _mat3(m: NDArray, v: NDArray) -> NDArray:
    """``v @ m.T`` for colours v (..., 3), written out element by element: a matrix product may take a different
    BLAS kernel (and round differently) for another array length or alignment, and the gamut mapping's searches
    would turn that round-off into different bytes for the same temperatures."""
    return np.stack([v[..., 0] * m[i, 0] + v[..., 1] * m[i, 1] + v[..., 2] * m[i, 2] for i in range(m.shape[0])],
                    axis=-1)


def _luminance(rgb: NDArray) -> NDArray:
    return _mat3(LUMINANCE_REC709[None, :], rgb)


def _lab(xyz: NDArray) -> NDArray:
    """CIE 1976 L*a*b* of XYZ (..., 3) relative to the white rgb (1, 1, 1) = D65, Y = 1."""
    f = _lab_f(xyz / _WHITE_XYZ)
    return np.stack([116.0 * f[..., 1] - 16.0, 500.0 * (f[..., 0] - f[..., 1]), 200.0 * (f[..., 1] - f[..., 2])],
                    axis=-1)


def delta_e_2000(lab1: ArrayLike, lab2: ArrayLike) -> NDArray[np.float64]:
    """CIEDE2000 colour difference of CIELAB colours (..., 3), k_L = k_C = k_H = 1 (Sharma, Wu, Dalal 2005,
    eqs. 1-22; hue angles in degrees, the mean hue of their eq. 14 with its four cases).

    >>> round(float(delta_e_2000([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485])), 4)  # their pair 1
    2.0425
    """
    # Contiguous copies of the components: numpy may evaluate a transcendental function of a strided view with
    # another loop than of a contiguous array, which can differ in the last bit (seen with arctan2, numpy 1.26).
    l1, a1, b1 = (c.copy() for c in np.moveaxis(np.asarray(lab1, dtype=np.float64), -1, 0))
    l2, a2, b2 = (c.copy() for c in np.moveaxis(np.asarray(lab2, dtype=np.float64), -1, 0))
    c_bar7 = ((np.hypot(a1, b1) + np.hypot(a2, b2)) / 2.0) ** 7
    g = 0.5 * (1.0 - np.sqrt(c_bar7 / (c_bar7 + 25.0 ** 7)))
    a1p, a2p = a1 * (1.0 + g), a2 * (1.0 + g)
    c1p, c2p = np.hypot(a1p, b1), np.hypot(a2p, b2)
    h1p = np.degrees(np.arctan2(b1, a1p)) % 360.0
    h2p = np.degrees(np.arctan2(b2, a2p)) % 360.0
    chroma = c1p * c2p != 0.0
    dh = h2p - h1p
    dh = np.where(dh > 180.0, dh - 360.0, np.where(dh < -180.0, dh + 360.0, dh))
    dh = np.where(chroma, dh, 0.0)
    d_hue = 2.0 * np.sqrt(c1p * c2p) * np.sin(np.radians(dh / 2.0))
    l_bar, c_bar = (l1 + l2) / 2.0, (c1p + c2p) / 2.0
    h_sum = h1p + h2p
    h_bar = np.where(np.abs(h1p - h2p) <= 180.0, h_sum / 2.0,
                     np.where(h_sum < 360.0, (h_sum + 360.0) / 2.0, (h_sum - 360.0) / 2.0))
    h_bar = np.where(chroma, h_bar, h_sum)
    t = (1.0 - 0.17 * np.cos(np.radians(h_bar - 30.0)) + 0.24 * np.cos(np.radians(2.0 * h_bar))
         + 0.32 * np.cos(np.radians(3.0 * h_bar + 6.0)) - 0.20 * np.cos(np.radians(4.0 * h_bar - 63.0)))
    c_bar7 = c_bar ** 7
    r_t = (-2.0 * np.sqrt(c_bar7 / (c_bar7 + 25.0 ** 7))
           * np.sin(np.radians(60.0 * np.exp(-(((h_bar - 275.0) / 25.0) ** 2)))))
    s_l = 1.0 + 0.015 * (l_bar - 50.0) ** 2 / np.sqrt(20.0 + (l_bar - 50.0) ** 2)
    s_c = 1.0 + 0.045 * c_bar
    s_h = 1.0 + 0.015 * c_bar * t
    dl, dc, dhh = (l2 - l1) / s_l, (c2p - c1p) / s_c, d_hue / s_h
    return np.sqrt(dl ** 2 + dc ** 2 + dhh ** 2 + r_t * dc * dhh)


def _edge_rgb(green: NDArray) -> NDArray:
    """Colours of luminance 1 on the red-green edge of the gamut (blue 0), by their green channel."""
    return np.stack([(1.0 - LUMINANCE_REC709[1] * green) / LUMINANCE_REC709[0], green, np.zeros_like(green)],
                    axis=-1)


def _hue_map(xyz: NDArray, rgb: NDArray) -> NDArray:
    """The ``"hue"`` gamut mapping of out-of-gamut colours ``rgb`` (n, 3) with XYZ ``xyz``, all of luminance 1.

    1. Constant CIELAB L* and hue angle: scale (a*, b*) by the largest s in [0, 1] that leaves every channel >= 0
       (bisection; s = 0 is the neutral of the same lightness, always inside). Blue is then set to 0 where it is
       negative in ``rgb``: a fire's red must not turn pink (this removes round-off, except below 440 K, where
       the constant-hue path enters through the red-blue edge; the result is then the red primary).
    2. The guarantee against a per-channel clip, max(rgb, 0) at luminance 1: where step 1 is further from the
       exact colour in CIEDE2000 (only between 446 and 720 K, by up to 0.75), move along the red-green
       edge toward the CIEDE2000-nearest point of that edge just far enough to be as close as the clip. That
       keeps the result continuous in temperature and the hue exact wherever the guarantee allows.
    """
    f = _lab_f(xyz / _WHITE_XYZ)
    fy = f[:, 1:2]
    d = f - fy  # (a*/500, 0, -b*/200): scaling it by s scales the chroma at constant L* and hue
    lo = np.zeros((xyz.shape[0], 1))
    hi = np.ones_like(lo)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        inside = _mat3(XYZ_TO_REC709, _lab_f_inv(fy + mid * d) * _WHITE_XYZ).min(axis=1, keepdims=True) >= 0.0
        lo = np.where(inside, mid, lo)
        hi = np.where(inside, hi, mid)
    mapped = np.maximum(_mat3(XYZ_TO_REC709, _lab_f_inv(fy + lo * d) * _WHITE_XYZ), 0.0)
    mapped[:, 2] = np.where(rgb[:, 2] < 0.0, 0.0, mapped[:, 2])
    mapped /= _luminance(mapped)

    # Step 2, only for colours that lost their blue (the others are already exact to the edge they reached).
    edge = rgb[:, 2] < 0.0
    if not edge.any():
        return mapped
    target = _lab(xyz[edge])
    g_hue = mapped[edge, 1]
    clip = np.maximum(rgb[edge], 0.0)
    clip /= _luminance(clip)
    de_clip = delta_e_2000(target, _lab(_mat3(REC709_TO_XYZ, clip)))

    def de(green):
        return delta_e_2000(target, _lab(_mat3(REC709_TO_XYZ, _edge_rgb(green))))

    # The CIEDE2000-nearest point of the edge lies toward red from the constant-hue one (more chroma): golden-
    # section search on [0, g_hue], where the difference is unimodal.
    a, b = np.zeros_like(g_hue), g_hue.copy()
    inv_phi = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(_BISECTIONS):
        c1, c2 = b - inv_phi * (b - a), a + inv_phi * (b - a)
        left = de(c1) <= de(c2)
        a, b = np.where(left, a, c1), np.where(left, c2, b)
    g_min = 0.5 * (a + b)
    worse = de(g_hue) > de_clip
    # Between g_min (closer than the clip) and g_hue (further), the green whose difference equals the clip's,
    # approached from the g_min side so the result is never further than the clip.
    lo_g, hi_g = g_min, g_hue.copy()
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo_g + hi_g)
        ok = de(mid) <= de_clip
        lo_g, hi_g = np.where(ok, mid, lo_g), np.where(ok, hi_g, mid)
    out = mapped[edge]
    out[worse] = _edge_rgb(lo_g[worse])
    mapped[edge] = out
    return mapped


def blackbody_rec709(temperature: ArrayLike, gamut: str = "hue") -> NDArray[np.float64]:
    """Linear Rec. 709 / sRGB-primaries colour of a blackbody, normalised to luminance 1.

    Below about 1900 K the Planckian locus lies outside the Rec. 709 gamut (blue goes negative, and below about
    890 K green too); see the module docstring for the choice of the default mapping.

    Parameters
    ----------
    temperature : ArrayLike
        Temperature in kelvin, finite and > 0, any shape.
    gamut : {"hue", "clip", "none"}
        ``"none"`` returns the exact, possibly negative, values. ``"hue"`` (the default) keeps the CIELAB
        lightness and hue angle and lowers the chroma until every channel is >= 0; blue stays 0 where the exact
        colour's is negative (no blue is added to a colour that has none). ``"clip"`` adds just enough white
        (1, 1, 1) = D65 that the smallest channel becomes 0: the colour moves along the straight line through
        the white point in xy, so its dominant wavelength is kept, but it loses much more purity (and gains
        blue below 890 K). In-gamut colours are unchanged by both.

    Returns
    -------
    NDArray[float64], shape temperature.shape + (3,)
        ``rgb @ LUMINANCE_REC709 == 1`` to round-off; ``>= 0`` unless ``gamut="none"``.

    Examples
    --------
    >>> blackbody_rec709(1000.0).round(4)
    array([3.3477, 0.4031, 0.    ])
    >>> blackbody_rec709(1000.0, gamut="clip").round(4)
    array([4.3036, 0.1189, 0.    ])
    """
    _check_gamut(gamut)
    xyz = blackbody_xyz(temperature)
    # Below a few kelvin Z is ~1e-300: products that underflow to 0 or a subnormal have that value.
    with np.errstate(under="ignore"):
        rgb = _mat3(XYZ_TO_REC709, xyz)
        if gamut == "clip":
            rgb -= np.minimum(rgb.min(axis=-1, keepdims=True), 0.0)
        elif gamut == "hue":
            out = (rgb < 0.0).any(axis=-1)
            if out.any():
                # Mapped at the luminance the table has (the luma weights, not XYZ's Y row, differ by < 5e-5).
                exact = rgb[out] / _luminance(rgb[out])
                rgb[out] = _hue_map(_mat3(REC709_TO_XYZ, exact), exact)
        rgb /= _luminance(rgb)
    return rgb


def rgb_to_xy(rgb: ArrayLike) -> NDArray[np.float64]:
    """CIE 1931 chromaticity of linear Rec. 709 colours (shape (..., 3) -> (..., 2)).

    Raises ParameterError unless every colour has a finite, positive X + Y + Z (black has no chromaticity).
    """
    a = _as_float_array("rgb", rgb)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise ParameterError(f"rgb must have shape (..., 3), got {a.shape}")
    xyz = a @ REC709_TO_XYZ.T
    total = xyz.sum(axis=-1)
    if not (np.isfinite(xyz).all() and (total > 0).all()):
        raise ParameterError("rgb must be finite with X + Y + Z > 0 (not black) to have a chromaticity")
    return _xyz_to_xy(xyz)


def _finite_heat(heat: ArrayLike) -> NDArray:
    h = np.asarray(heat)
    if h.dtype.kind not in "biuf":
        raise ParameterError(f"heat must be real numbers in [0, 1], got an array of dtype {h.dtype}")
    if h.dtype.kind == "f" and not np.isfinite(h).all():
        n_nan = int(np.isnan(h).sum())
        n_inf = int(np.isinf(h).sum())
        raise ParameterError(f"heat must be finite, got {n_nan} NaN and {n_inf} infinite value(s) out of "
                             f"{h.size}; replace them (e.g. with np.nan_to_num) before the look-up")
    return np.clip(h, 0, 1)  # clip in the input dtype: casting 1e300 to float32 first would overflow


@functools.lru_cache(maxsize=16)
def _table_samples(t_min: float, t_max: float, size: int, gamut: str) -> tuple[NDArray, NDArray]:
    # Shared, read-only: the "hue" mapping's searches take ~0.1 s for 1024 cool samples, and every generator,
    # flame bake and Auto Size trial builds the same table.
    temperatures = _read_only(np.linspace(t_min, t_max, size))
    return temperatures, _read_only(blackbody_rec709(temperatures, gamut))


class BlackbodyTable:
    """Heat -> colour look-up table (the paper's Fig. 7): heat in [0, 1] maps linearly to temperature,
    ``T = t_min + heat * (t_max - t_min)``, and the colour is interpolated linearly in heat between
    ``size`` samples of :func:`blackbody_rec709` (luminance 1). Heat outside [0, 1] is clipped.

    Parameters
    ----------
    t_min, t_max : float
        Temperatures in K for heat 0 and heat 1; 1 <= t_min <= t_max <= 1e5 (equal gives a constant colour).
    size : int
        Number of samples, 2 to 65536.
    gamut : {"hue", "clip", "none"}
        See :func:`blackbody_rec709`.

    Examples
    --------
    >>> BlackbodyTable(1000.0, 2000.0, size=256)([[0.0, 0.5, 1.0]]).shape
    (1, 3, 3)
    """

    def __init__(self, t_min: float = 1000.0, t_max: float = 2000.0, size: int = 1024,
                 gamut: str = "hue") -> None:
        self.t_min = validate.finite("t_min", t_min, 1.0, 1e5)
        self.t_max = validate.finite("t_max", t_max, 1.0, 1e5)
        if self.t_min > self.t_max:
            raise ParameterError(f"t_min ({self.t_min:g} K) must be <= t_max ({self.t_max:g} K); swap them")
        self.size = validate.integer("size", size, 2, 65536)
        self.gamut = _check_gamut(gamut)
        self.temperatures, self.rgb = _table_samples(self.t_min, self.t_max, self.size, self.gamut)
        self._luts: dict[np.dtype, tuple[NDArray, NDArray]] = {}

    def __repr__(self) -> str:
        return (f"BlackbodyTable(t_min={self.t_min:g}, t_max={self.t_max:g}, size={self.size}, "
                f"gamut={self.gamut!r})")

    def _lut(self, work: np.dtype) -> tuple[NDArray, NDArray]:
        if work not in self._luts:
            values = self.rgb.astype(work)
            # Slope per cell, with a zero row at the end so that heat 1 (position size - 1) indexes the last
            # sample with fraction 0 and returns it exactly, without a clamp of the index.
            slopes = np.zeros_like(values)
            slopes[:-1] = np.diff(values, axis=0)
            self._luts[work] = (values, slopes)
        return self._luts[work]

    def __call__(self, heat: ArrayLike, dtype: DTypeLike = np.float32) -> NDArray:
        """Colours for ``heat`` (any shape), shape heat.shape + (3,), in ``dtype`` (a float type).

        Computed in float32 unless float64 is asked for; heat 0 and 1 return ``rgb[0]`` and ``rgb[-1]``
        exactly (as cast to ``dtype``).
        """
        out_dtype = np.dtype(dtype)
        if out_dtype.kind != "f":
            raise ParameterError(f"dtype must be a floating-point type such as np.float32, got {out_dtype}")
        work = np.dtype(np.float64) if out_dtype == np.float64 else np.dtype(np.float32)
        values, slopes = self._lut(work)
        pos = _finite_heat(heat).astype(work)
        pos *= self.size - 1
        cell = np.floor(pos)
        pos -= cell  # fraction in [0, 1)
        index = cell.astype(np.intp)
        out = np.take(values, index, axis=0)
        step = np.take(slopes, index, axis=0)
        step *= pos[..., None]
        out += step
        return out.astype(out_dtype, copy=False)

    def temperature(self, heat: ArrayLike) -> NDArray[np.float64]:
        """Temperature in K for ``heat`` (clipped to [0, 1]); exactly t_min at 0 and t_max at 1."""
        h = _finite_heat(heat).astype(np.float64)
        return np.where(h == 1.0, self.t_max, self.t_min + h * (self.t_max - self.t_min))
