"""A buoyant D2Q9 lattice-Boltzmann flow with a D2Q5 temperature field: the "real" flame of the flame sprites.

The paper's fire (Sec. 5.6) is a cellular automaton that it calls a simplified lattice-Boltzmann method; this
module is the unsimplified one, in lattice units (dx = dt = 1, c_s^2 = 1/3), float32 throughout:

- Flow: D2Q9, multiple-relaxation-time collision in the moment basis of Lallemand & Luo (2000), with their
  incompressible equilibria (rho_0 = 1 in the momentum terms). The shear moments relax at
  ``s_nu = 1 / tau_eff``; ``tau_eff`` adds a Smagorinsky eddy viscosity computed locally from the
  non-equilibrium momentum flux (Hou et al. 1996; Yu, Girimaji & Luo 2005).
- Buoyancy: Boussinesq, F = g beta (T - T_0) e_y with T_0 = 0 (ambient) and rho_0 = 1, applied with Guo, Zheng &
  Shi (2002) forcing written in moment space; the velocity is u = j + F / 2.
- Temperature: D2Q5 BGK advection-diffusion, equilibrium w_i T (1 + 3 c_i . u), diffusivity
  kappa = (tau_T - 1/2) / 3, plus Newtonian cooling: each step multiplies the (clipped) temperature by 1 - k, so
  a still, uniform gas has T_t = (1 - k)^t T_0, the discrete form of dT/dt = -k T. It falls slightly faster than
  exp(-k t), by a factor exp(-t k^2 / 2) to first order: 0.5 % after 100 steps at k = 0.01 (0.005 % at the
  flame's default k = 0.001). Heat sources are added by the caller (:meth:`LbmSolver.relax_temperature`).

Why MRT + Smagorinsky (the stabilisation the flame needs): near tau = 1/2 the BGK collision over-relaxes every
non-conserved moment at a rate close to 2, so the energy and ghost modes, which carry no physics, ring and grow.
MRT relaxes those at their own fixed rates whatever the viscosity (Lallemand & Luo's linearly optimised
1.64, 1.54 and 1.9), the remaining risk at tau -> 1/2 being the physical one: an under-resolved shear layer
whose gradients outgrow the grid. Smagorinsky adds viscosity exactly there, in proportion to the local strain
rate and none in smooth regions, so the flame keeps its low-viscosity look while ``tau_eff`` stays away from
1/2 where the flow is violent. Both are local; the eddy viscosity costs ~12 array operations a step. Measured
on the hard case of the tests (tau = 0.501, strongest source, buoyancy at the Mach limit, closed 32 x 64 box):
BGK fails after 1,400 steps and MRT with slow heat-flux relaxation (s_q = 1.2) after 9,500; MRT with these
rates survives 10,000 steps alone (max |u| 0.23), and with the Smagorinsky term too (max |u| 0.15-0.18).

Boundaries: bottom no-slip wall (halfway bounce-back; adiabatic for T). ``"open"``: the top and both sides are
pressure boundaries (rho = 1, velocity and temperature extrapolated) by non-equilibrium extrapolation (Guo,
Zheng & Shi 2002b), inside a sponge layer whose viscosity ramps up so eddies are damped before they reach them.
A free-standing flame entrains air from its sides and sheds heat through the top; periodic sides would feed
the flame's own heat back to it, which piles up and makes the whole domain drift.
Two open sides at the same pressure also let a uniform cross wind grow from round-off (nothing resists it), so
the sponge damps the horizontal momentum toward still air, j_x -> (1 - sigma) j_x (Rayleigh damping); the
vertical momentum is left free, so hot gas still leaves through the top.
``"closed"``: bounce-back on all four sides; mass is then conserved to round-off. For validation against flows
with known solutions (tests/engine/test_lbm.py): ``"channel"``, periodic sides and walls at the bottom and top
(shear-wave decay measures the viscosity); ``"periodic"``, periodic on all four sides (Taylor-Green vortex decay);
``"vertical_channel"``, walls on the left and right and periodic bottom and top, where ``body_force`` (a uniform
acceleration along +y, added to the buoyancy) drives Poiseuille flow. Both converge at second order in the grid
spacing (measured in the tests).

Stable region (checked): tau >= TAU_MIN, tau_T >= 1/2 + 3 KAPPA_MIN, and the buoyant free-fall speed
``sqrt(2 g beta ny)`` (an upper bound of |u| for T <= 1) below U_MAX, so |u| stays below Mach 0.35 where the
second-order equilibria are accurate and every D2Q5 equilibrium population is positive. While running,
max |u| and the temperature range are checked every ``check_every`` steps: a run that leaves the stable region
raises :class:`ParameterError` saying what to change, instead of producing NaN.

Performance: populations are stored as deviations from the rest equilibrium, h_i = f_i - w_i, which keeps
float32 round-off relative to the flow, not to rho = 1 (Skordos 1993; Lehmann et al. 2022). Moments and the
return to populations are two small matrix products (BLAS); streaming is fused into the final addition by
writing each population at a flat offset c_x + c_y (nx + 2) into the next buffer, with one layer of ghost cells
repaired afterwards, so no separate streaming copy or ``np.roll`` is needed.

References
----------
- P. Lallemand, L.-S. Luo, "Theory of the lattice Boltzmann method: dispersion, dissipation, isotropy, Galilean
  invariance, and stability", Phys. Rev. E 61, 6546 (2000): the moment basis M and the equilibria.
- Z. Guo, C. Zheng, B. Shi, "Discrete lattice effects on the forcing term in the lattice Boltzmann method",
  Phys. Rev. E 65, 046308 (2002); the forcing moments below are M applied to their F_i.
- Z. Guo, C. Zheng, B. Shi, "Non-equilibrium extrapolation method for velocity and pressure boundary conditions
  in the lattice Boltzmann method", Chin. Phys. 11, 366 (2002).
- S. Hou, J. Sterling, S. Chen, G. Doolen, "A lattice Boltzmann subgrid model for high Reynolds number flows",
  Fields Inst. Commun. 6, 151 (1996); H. Yu, S. Girimaji, L.-S. Luo, J. Comput. Phys. 209, 599 (2005).
- P. Skordos, "Initial and boundary conditions for the lattice Boltzmann method", Phys. Rev. E 48, 4823 (1993);
  M. Lehmann et al., "On the accuracy and performance of the lattice Boltzmann method with 64-bit, 32-bit, and
  customized 16-bit number formats", Phys. Rev. E 106, 015308 (2022).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from . import validate
from .errors import ParameterError

__all__ = ["CX", "CY", "WEIGHTS", "M_MOMENTS", "TAU_MIN", "KAPPA_MIN", "U_MAX", "U_HARD", "MAX_BYTES",
           "BYTES_PER_CELL", "BOUNDARIES", "LbmSolver", "buoyancy_for_speed", "exact_sum_float32"]

# D2Q9 in Lallemand & Luo's order: rest, E, N, W, S, NE, NW, SW, SE.
CX = np.array([0, 1, 0, -1, 0, 1, -1, -1, 1])
CY = np.array([0, 0, 1, 0, -1, 1, 1, -1, -1])
WEIGHTS = np.array([4 / 9] + [1 / 9] * 4 + [1 / 36] * 4)
# D2Q5 for the temperature: rest, E, N, W, S; c_s^2 = 1/3 with these weights.
CX5 = np.array([0, 1, 0, -1, 0])
CY5 = np.array([0, 0, 1, 0, -1])
WEIGHTS5 = np.array([1 / 3] + [1 / 6] * 4)

#: Lallemand & Luo's moments, rows rho, e, eps, j_x, q_x, j_y, q_y, p_xx, p_xy.
M_MOMENTS = np.array([[1, 1, 1, 1, 1, 1, 1, 1, 1],
                      [-4, -1, -1, -1, -1, 2, 2, 2, 2],
                      [4, -2, -2, -2, -2, 1, 1, 1, 1],
                      [0, 1, 0, -1, 0, 1, -1, -1, 1],
                      [0, -2, 0, 2, 0, 1, -1, -1, 1],
                      [0, 0, 1, 0, -1, 1, 1, -1, -1],
                      [0, 0, -2, 0, 2, 1, 1, -1, -1],
                      [0, 1, -1, 1, -1, 0, 0, 0, 0],
                      [0, 0, 0, 0, 0, 1, -1, 1, -1]], dtype=np.float64)
_RHO, _E, _EPS, _JX, _QX, _JY, _QY, _PXX, _PXY = range(9)

#: Smallest shear relaxation time accepted (viscosity 3.3e-4): at 1/2 the viscosity vanishes.
TAU_MIN = 0.5 + 1e-3
#: Smallest temperature diffusivity; the D2Q5 BGK over-relaxes (tau_T -> 1/2) below it.
KAPPA_MIN = 1e-3
#: Largest buoyant free-fall speed accepted, cells per step (Mach 0.35).
U_MAX = 0.2
#: A running simulation whose max |u| exceeds this (Mach 0.6) is stopped with an error.
U_HARD = 0.35
#: Relaxation rates of the energy, energy-square and heat-flux moments: Lallemand & Luo's (2000, Sec. V)
#: values from linear stability. Any rate in (0, 2) leaves the Navier-Stokes limit unchanged (they set the bulk
#: viscosity and the ghost modes); a slow s_q (1.2) loses the hard case without the eddy viscosity.
S_E, S_EPS, S_Q = 1.64, 1.54, 1.9
#: Sponge viscosity at the open boundaries: tau ramps quadratically to this over the sponge cells.
TAU_SPONGE = 1.0
#: Rayleigh damping rate of u_x per step at the open boundaries (ramped like the sponge viscosity).
SIGMA_SPONGE = 0.05
#: The boundary modes of :class:`LbmSolver` (see the module docstring).
BOUNDARIES = ("open", "closed", "channel", "periodic", "vertical_channel")
#: Memory limit for one solver, bytes.
MAX_BYTES = 1536 * 2 ** 20
#: float32 values held per padded cell: 2 x 9 populations, 10 moment rows, 9 post-collision rows,
#: 2 x 9 temperature rows (5 populations + T, clipped T, u T, v T), 5 post-collision rows, 6 scratch fields
#: and 4 per-cell relaxation fields.
BYTES_PER_CELL = 4 * (18 + 10 + 9 + 18 + 5 + 6 + 4)


def exact_sum_float32(weights: NDArray, total: float = 1.0) -> NDArray[np.float32]:
    """``weights * total`` in float32 with the entries summing to float32(total) exactly.

    Rounded one by one, the D2Q5 weights 1/3, 1/6, 1/6, 1/6, 1/6 sum to 1 + 2.98e-8 in float32: every collision
    and every heat source then multiplied the heat by that much (+3e-8 of the heat per step, +5.9e-4 after 20,000
    steps). Here the moving weights are rounded and the rest weight takes up the difference, which is exact in
    float32 (a few ulp of the largest weight; checked)."""
    w = np.asarray(weights, dtype=np.float64) * float(total)
    out = w.astype(np.float32)
    target = float(np.float32(total))
    out[0] = np.float32(target - float(out[1:].astype(np.float64).sum()))
    if float(out.astype(np.float64).sum()) != target:
        raise AssertionError(f"float32 weights {out} do not sum to {target} exactly")
    return out


def buoyancy_for_speed(speed: float, height: int) -> float:
    """g beta (cells/step^2 per unit temperature) whose free-fall speed over ``height`` cells, sqrt(2 g beta
    height) for T = 1, is ``speed`` (cells/step)."""
    return float(speed) ** 2 / (2.0 * float(height))


_W5_F32 = exact_sum_float32(WEIGHTS5)  # heat sources add exactly what they say


def padded_length(n: int) -> int:
    """Row length (float32 elements) for n values: a multiple of 16, so that every row starts on a 64-byte
    cache line (no split loads at the row starts; measured neutral on the benchmark machine)."""
    return -(-n // 16) * 16


def aligned_zeros(shape: tuple[int, ...] | int, dtype=np.float32) -> NDArray:
    """Zeros whose rows (last axis) start 64-byte aligned, with a 64-byte gap between consecutive rows.

    The gap matters: numpy checks whether a ufunc's inputs and output may overlap from their address
    ranges, and two rows that touch (the rows of a C-contiguous array) count as overlapping, so every
    operation between them goes through a temporary copy: 4x slower (0.56 against 0.14 ns per cell, measured
    by benchmarks/bench_flame.py). The last axis should be a multiple of 16 elements (:func:`padded_length`).
    """
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    dt = np.dtype(dtype)
    n = shape[-1]
    stride = -(-(n * dt.itemsize + 64) // 64) * 64 // dt.itemsize
    rows = int(np.prod(shape[:-1], dtype=np.int64))
    buf = np.zeros(rows * stride * dt.itemsize + 64, np.uint8)
    off = -buf.ctypes.data % 64
    flat = buf[off:off + rows * stride * dt.itemsize].view(dt)
    return flat.reshape(shape[:-1] + (stride,))[..., :n]


def _shift_slices(s: int, n: int) -> tuple[slice, slice]:
    """(source, destination) slices of a flat array of length n for a move by s elements."""
    if s >= 0:
        return slice(0, n - s), slice(s, n)
    return slice(-s, n), slice(0, n + s)


class LbmSolver:
    """D2Q9 MRT flow with Smagorinsky LES, Boussinesq buoyancy and a D2Q5 temperature, on ``nx`` x ``ny`` cells.

    Coordinates are lattice cells with y up: row 0 of :meth:`temperature` is the bottom (the wall).

    Parameters
    ----------
    nx, ny : int
        Interior size in cells, >= 4.
    tau : float
        Shear relaxation time, >= TAU_MIN; kinematic viscosity (tau - 1/2) / 3.
    smagorinsky : float
        Smagorinsky constant C in [0, 0.5]; 0 switches the eddy viscosity off (faster, less robust).
    buoyancy : float
        g beta >= 0 in cells/step^2 per unit temperature.
    diffusivity : float
        Temperature diffusivity kappa >= KAPPA_MIN, cells^2/step.
    cooling : float
        Newtonian cooling k in [0, 0.5] per step: T -> (1 - k) T each step (discrete; see the module docstring).
    boundary : {"open", "closed", "channel", "periodic", "vertical_channel"}
        See the module docstring; the flame uses "open".
    body_force : float
        Uniform acceleration along +y in cells/step^2, added to the buoyancy g beta T (0 for the flame).
    sponge : int
        Cells next to the open top and sides where the viscosity ramps up to that of TAU_SPONGE.
    check_every : int
        Steps between stability checks.

    Examples
    --------
    >>> s = LbmSolver(16, 32, tau=0.6, buoyancy=1e-4, boundary="closed")
    >>> s.relax_temperature(slice(2, 6), slice(6, 10), np.float32(1.0))
    >>> s.step(10)
    >>> bool(np.isfinite(s.temperature()).all()), s.steps
    (True, 10)
    """

    def __init__(self, nx: int, ny: int, *, tau: float = 0.52, smagorinsky: float = 0.1, buoyancy: float = 0.0,
                 diffusivity: float = 0.005, cooling: float = 0.0, boundary: str = "open", sponge: int = 0,
                 check_every: int = 32, body_force: float = 0.0):
        self.nx = validate.integer("nx", nx, 4, 16384)
        self.ny = validate.integer("ny", ny, 4, 16384)
        self.tau = validate.finite("tau", tau, None, 1e3)
        if not self.tau >= TAU_MIN:
            raise ParameterError(f"the LBM relaxation time tau must be >= {TAU_MIN:g} (viscosity "
                                 f"{(TAU_MIN - 0.5) / 3:.2g}) for a stable flow, got {self.tau:g}; raise it")
        self.smagorinsky = validate.finite("smagorinsky", smagorinsky, 0.0, 0.5)
        self.buoyancy = validate.finite("buoyancy", buoyancy, 0.0, 1.0)
        self.diffusivity = validate.finite("diffusivity", diffusivity, None, 10.0)
        if not self.diffusivity >= KAPPA_MIN:
            raise ParameterError(f"the temperature diffusivity must be >= {KAPPA_MIN:g} cells^2/step for a "
                                 f"stable D2Q5 lattice, got {self.diffusivity:g}; raise it")
        self.cooling = validate.finite("cooling", cooling, 0.0, 0.5)
        if boundary not in BOUNDARIES:
            raise ParameterError(f"boundary must be one of {', '.join(map(repr, BOUNDARIES))}, got {boundary!r}")
        self.boundary = boundary
        self.body_force = validate.finite("body_force", body_force, -0.01, 0.01)
        self.sponge = validate.integer("sponge", sponge, 0, min(self.ny, self.nx) // 2)
        self.check_every = validate.integer("check_every", check_every, 1, 10 ** 6)
        u_ff = math.sqrt(2.0 * self.buoyancy * self.ny)
        if u_ff > U_MAX * (1 + 1e-9):
            raise ParameterError(
                f"buoyancy {self.buoyancy:.3g} over {self.ny} cells lets the flow reach {u_ff:.3f} cells/step, "
                f"above the stable {U_MAX} (Mach 0.35): lower the buoyancy (flame speed) to <= "
                f"{buoyancy_for_speed(U_MAX, self.ny):.3g} or use fewer cells and more steps per frame")
        self.wp = self.nx + 2  # padded row length: one ghost column each side, one ghost row top and bottom
        self.cells = (self.ny + 2) * self.wp
        self.size = padded_length(self.cells)  # every field is a flat, 64-byte aligned row of this length
        need = self.size * BYTES_PER_CELL
        if need > MAX_BYTES:
            raise ParameterError(f"an LBM grid of {self.nx} x {self.ny} cells needs {need / 2 ** 20:.0f} MiB, "
                                 f"above the {MAX_BYTES / 2 ** 20:.0f} MiB limit; lower the width or height")
        self._build_matrices()
        self._allocate()
        self.steps = 0

    # ------------------------------------------------------------------ set-up
    def _build_matrices(self) -> None:
        # float64 to build (exact rationals, one rounding to float32 at the end).
        m = M_MOMENTS
        minv = np.linalg.inv(m)
        # First product: the linear parts of the residuals, rows
        #   e + 2 rho, eps - rho, q_x + j_x, q_y + j_y, j_x, j_y, p_xx, p_xy
        # (with h = f - w: e(f) - e_eq(f) = e(h) + 2 drho - 3 j^2 and eps(f) - eps_eq(f) = eps(h) - drho + 3 j^2).
        # The first two rows are divided by 3 (and their columns of C multiplied by 3) so that the 3 j^2 of the
        # equilibria becomes a plain j^2: one array operation less per step.
        mp = np.stack([(m[_E] + 2 * m[_RHO]) / 3, (m[_EPS] - m[_RHO]) / 3, m[_QX] + m[_JX], m[_QY] + m[_JY],
                       m[_JX], m[_JY], m[_PXX], m[_PXY]])
        # Second product: Delta m = C @ R with R = [e-res, eps-res, qx-res, qy-res, u_y F_y, u_x F_y,
        # s_nu * (pxx-res), s_nu * (pxy-res), F_y]; the *-res rows are m - m_eq plus half the Guo forcing
        # moment where it belongs to a per-cell rate (s_nu), so that (1 - s/2) F_m splits into constants.
        # Guo's force moments for F = (0, F_y): e: 6 u.F, eps: -6 u.F, j_y: F_y, q_y: -F_y,
        # p_xx: -2 u_y F_y, p_xy: u_x F_y.
        c = np.zeros((9, 10))
        c[_E, 0], c[_EPS, 1], c[_QX, 2], c[_QY, 3] = -3 * S_E, -3 * S_EPS, -S_Q, -S_Q
        c[_E, 4] = 6 * (1 - S_E / 2)
        c[_EPS, 4] = -6 * (1 - S_EPS / 2)
        c[_PXX, 4] = -2.0  # -s_nu (pneq - u_y F_y) - 2 u_y F_y  ==  -s_nu pneq + (1 - s_nu/2)(-2 u_y F_y)
        c[_PXY, 5] = 1.0   # -s_nu (pneq + u_x F_y / 2) + u_x F_y == -s_nu pneq + (1 - s_nu/2) u_x F_y
        c[_PXX, 6] = -1.0
        c[_PXY, 7] = -1.0
        c[_JY, 8] = 1.0
        c[_QY, 8] = -(1 - S_Q / 2)
        c[_JX, 9] = -1.0   # sponge: row 9 is sigma j_x
        self._mp = mp.astype(np.float32)
        self._g = (minv @ c).astype(np.float32)
        # D2Q5 with the temperature clipped to [0, 1] first: the populations get w_i (Tc - T), which makes
        # their sum Tc, then BGK toward w_i Tc (1 + 3 c_i . u) and cooling -k w_i Tc. Collected:
        #   g_i* = (1 - w) g_i + w_i ((1 - k) Tc - (1 - w) T) + 3 w w_i c_i . (u Tc),
        # rows of [g_0..g_4, T, Tc, u_x Tc, u_y Tc].
        om = 1.0 / (0.5 + 3.0 * self.diffusivity)
        cg = np.zeros((5, 9))
        cg[:, :5] = np.eye(5) * (1 - om)
        cg[:, 7] = 3 * om * WEIGHTS5 * CX5
        cg[:, 8] = 3 * om * WEIGHTS5 * CY5
        self._cg = cg.astype(np.float32)
        # The heat is sum_i g_i*: columns 5 and 6 must sum to exactly -(1 - w) and (1 - k) as float32, or every
        # step scales the heat by their rounding (see exact_sum_float32).
        self._cg[:, 5] = -exact_sum_float32(WEIGHTS5, np.float32(1 - om))
        self._cg[:, 6] = exact_sum_float32(WEIGHTS5, 1 - self.cooling)
        self.omega_t = om

    def _allocate(self) -> None:
        n = self.size
        self._h = [aligned_zeros((9, n)), aligned_zeros((9, n))]
        self._y = [aligned_zeros((9, n)), aligned_zeros((9, n))]
        self._x = aligned_zeros((10, n))
        self._post = aligned_zeros((9, n))
        self._postg = aligned_zeros((5, n))
        self._t = aligned_zeros((6, n))
        # Per-cell shear relaxation: tau everywhere, ramped up toward the open boundaries, and the damping of
        # u_x there (only an open domain has a sponge; the closed box then skips the damping row).
        tau0 = np.full((self.ny + 2, self.wp), self.tau, np.float64)
        sigma = np.zeros_like(tau0)
        if self.boundary == "open" and self.sponge > 0:
            y = np.arange(self.ny + 2)[:, None] - 0.5   # distance of a cell centre to the open boundary
            x = np.arange(self.wp)[None, :] - 0.5
            d = np.minimum(np.minimum(x, self.nx + 1 - x), self.ny + 1 - y)
            ramp = np.clip(1.0 - d / self.sponge, 0.0, 1.0) ** 2
            tau0 = self.tau + (max(TAU_SPONGE, self.tau) - self.tau) * ramp
            sigma = SIGMA_SPONGE * ramp
        self._rows = 10 if sigma.any() else 9
        self._sigma = aligned_zeros(n)
        self._sigma[:self.cells] = sigma.reshape(-1)
        self._tau0, self._tau0sq, self._s0 = aligned_zeros((3, n))
        self._tau0[:self.cells] = tau0.reshape(-1)
        self._tau0sq[:self.cells] = tau0.reshape(-1) ** 2
        self._s0[:self.cells] = 1.0 / tau0.reshape(-1)
        self._tau0[self.cells:] = self.tau        # the alignment padding after the last row
        self._tau0sq[self.cells:] = self.tau ** 2
        self._s0[self.cells:] = 1 / self.tau
        # Smagorinsky: tau_eff = (tau0 + sqrt(tau0^2 + 18 sqrt(2) C^2 Q)) / 2 with Q = |Pi_neq| (deviatoric),
        # and |Pi|^2 = (pxx^2 + 4 pxy^2) / 2, so 18 sqrt(2) C^2 Q = 18 C^2 sqrt(pxx^2 + 4 pxy^2).
        self._les = np.float32(18.0 * self.smagorinsky ** 2)
        self._stream9 = [_shift_slices(int(CX[i] + CY[i] * self.wp), n) for i in range(9)]
        self._stream5 = [_shift_slices(int(CX5[i] + CY5[i] * self.wp), n) for i in range(5)]
        self._p = 0

    # ------------------------------------------------------------------ views
    def _grid(self, a: NDArray) -> NDArray:
        return a[..., :self.cells].reshape(a.shape[:-1] + (self.ny + 2, self.wp))

    @property
    def populations(self) -> NDArray[np.float32]:
        """Current D2Q9 populations f_i = w_i + h_i, interior cells, shape (9, ny, nx) (a copy)."""
        h = self._grid(self._h[self._p])[:, 1:-1, 1:-1]
        return h + WEIGHTS.astype(np.float32)[:, None, None]

    def temperature(self) -> NDArray[np.float32]:
        """Temperature of the interior cells, shape (ny, nx), row 0 at the bottom (a new array)."""
        g = self._grid(self._y[self._p][:5])[:, 1:-1, 1:-1]
        return g.sum(axis=0, dtype=np.float32)

    def density(self) -> NDArray[np.float32]:
        h = self._grid(self._h[self._p])[:, 1:-1, 1:-1]
        return 1.0 + h.sum(axis=0, dtype=np.float32)

    def velocity(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(u_x, u_y) of the interior cells in cells/step, without the half-force correction."""
        h = self._grid(self._h[self._p])[:, 1:-1, 1:-1]
        ux = np.tensordot(CX.astype(np.float32), h, axes=1)
        uy = np.tensordot(CY.astype(np.float32), h, axes=1)
        return ux, uy

    def mass(self) -> float:
        """Total mass sum(rho) of the interior, accumulated in float64 (the test measures 1e-7 changes)."""
        h = self._grid(self._h[self._p])[:, 1:-1, 1:-1]
        return float(self.nx * self.ny + h.sum(dtype=np.float64))

    def heat(self) -> float:
        return float(self.temperature().sum(dtype=np.float64))

    def state(self) -> tuple:
        """A copy of everything that decides the following steps (for checkpoints)."""
        return (self.steps, self._h[self._p].copy(), self._y[self._p][:5].copy())

    def restore(self, state: tuple) -> None:
        steps, h, g = state
        self._p = 0
        self._h[0][...] = h
        self._y[0][:5] = g
        self.steps = steps

    def set_equilibrium(self, ux: NDArray, uy: NDArray, drho: NDArray | float = 0.0,
                        temperature: NDArray | float | None = None) -> None:
        """Start from the equilibrium of given fields on the interior cells (shape (ny, nx), row 0 at the bottom,
        broadcast): velocity (ux, uy) in cells/step, density deviation ``drho`` = rho - 1 (a pressure field
        p = drho / 3), and, unless None, the temperature. Populations are the incompressible equilibria the
        collision relaxes to, w_i (drho + 3 c.u + 4.5 (c.u)^2 - 1.5 u^2) and w_i T (1 + 3 c.u); the validation
        flows of the tests start from them."""
        shape = (self.ny, self.nx)
        try:
            ux, uy, drho = (np.broadcast_to(np.asarray(a, dtype=np.float64), shape) for a in (ux, uy, drho))
        except ValueError as exc:
            raise ParameterError(f"fields must broadcast to the interior, shape {shape}") from exc
        if not (np.isfinite(ux).all() and np.isfinite(uy).all() and np.isfinite(drho).all()):
            raise ParameterError("velocity and density fields must be finite")
        if float(np.hypot(ux, uy).max()) > U_HARD:
            raise ParameterError(f"a velocity above {U_HARD} cells/step (Mach 0.6) is outside the stable region")
        cu = CX[:, None, None] * ux[None] + CY[:, None, None] * uy[None]
        h = WEIGHTS[:, None, None] * (drho[None] + 3 * cu + 4.5 * cu ** 2 - 1.5 * (ux ** 2 + uy ** 2)[None])
        self._grid(self._h[self._p])[:, 1:-1, 1:-1] = h
        if temperature is not None:
            t = np.broadcast_to(np.asarray(temperature, dtype=np.float64), shape)
            if not np.isfinite(t).all():
                raise ParameterError("the temperature field must be finite")
            cu5 = CX5[:, None, None] * ux[None] + CY5[:, None, None] * uy[None]
            self._grid(self._y[self._p][:5])[:, 1:-1, 1:-1] = WEIGHTS5[:, None, None] * t[None] * (1 + 3 * cu5)

    # ------------------------------------------------------------------ sources
    def relax_temperature(self, rows: slice, cols: slice, rate: NDArray, target: float = 1.0) -> None:
        """Move the temperature of interior cells ``[rows, cols]`` (y up) toward ``target`` by ``rate`` in
        [0, 1] (broadcast to the block): T += rate (target - T), added isotropically (w_i dT) to the
        populations. A relaxation, not an addition, so a strong source can never push T above ``target``."""
        g = self._grid(self._y[self._p][:5])
        r0, r1, _ = rows.indices(self.ny)
        c0, c1, _ = cols.indices(self.nx)
        blk = g[:, r0 + 1:r1 + 1, c0 + 1:c1 + 1]
        t = blk.sum(axis=0, dtype=np.float32)
        dt = np.float32(target) - t
        dt *= np.clip(rate, 0.0, 1.0).astype(np.float32)
        blk += _W5_F32[:, None, None] * dt

    # ------------------------------------------------------------------ the step
    def step(self, n: int = 1) -> None:
        """Advance ``n`` time steps."""
        for _ in range(validate.integer("steps", n, 0)):
            self._step()

    def _step(self) -> None:
        p = self._p
        h, hn = self._h[p], self._h[1 - p]
        y, yn = self._y[p], self._y[1 - p]
        x, post, postg = self._x, self._post, self._postg
        t1, jyp, jx2, jy2, j2, s = self._t
        g, traw, temp = y[:5], y[5], y[6]
        mul, add, sub = np.multiply, np.add, np.subtract

        add(g[0], g[1], out=traw)
        traw += g[2]
        traw += g[3]
        traw += g[4]
        # The low-diffusivity D2Q5 lattice is second-order and so not monotone (Godunov): sharp fronts over-
        # and undershoot. Clipping T to [0, 1] before it is used (buoyancy, equilibrium) removes the dark
        # rings and negative buoyancy this would give; it changes the heat only where T left [0, 1].
        np.clip(traw, np.float32(0.0), np.float32(1.0), out=temp)
        # The three small-matrix products are einsum's own loops, not BLAS: OpenBLAS threads a 9 x N product, and
        # on a busy machine its threads wait for cores (14 ms a product instead of 0.2 ms at N = 20000, measured);
        # einsum runs in this thread and sums in the same order on every machine.
        np.einsum("ij,jn->in", self._mp, h, out=x[:8])
        e_r, eps_r, qx_r, qy_r, jx, jy, pxx_r, pxy_r, fy, damp = x
        mul(temp, np.float32(self.buoyancy), out=fy)            # Boussinesq F_y = g beta T
        if self.body_force:
            fy += np.float32(self.body_force)                   # (+ a uniform body force, for validation)
        mul(fy, np.float32(0.5), out=t1)
        add(jy, t1, out=jyp)                                    # u_y = j_y + F_y / 2 (incompressible, rho_0 = 1)
        qy_r += t1                                              # q_y + rho_0 u_y
        mul(jx, jx, out=jx2)
        mul(jyp, jyp, out=jy2)
        add(jx2, jy2, out=j2)
        if (self.steps + 1) % self.check_every == 0:
            self._check(j2, temp)
        e_r -= j2                                               # (e - e_eq) / 3
        eps_r += j2                                             # (eps - eps_eq) / 3
        sub(jy2, jx2, out=jy2)
        pxx_r += jy2                                            # p_xx - (u_x^2 - u_y^2)
        mul(jx, jy, out=t1)                                     # u_x (u_y - F_y/2): the shifted p_xy residual
        pxy_r -= t1
        if self._rows == 10:
            mul(jx, self._sigma, out=damp)                      # sponge: sigma u_x
        mul(jx, temp, out=y[7])                                 # u_x T, u_y T for the temperature
        mul(jyp, temp, out=y[8])
        mul(jx, fy, out=jy)                                     # row 5 := u_x F_y
        mul(jyp, fy, out=jx)                                    # row 4 := u_y F_y
        pxx_r -= jx
        if self._les:
            mul(pxx_r, pxx_r, out=t1)
            mul(pxy_r, pxy_r, out=s)
            s *= np.float32(4.0)
            t1 += s
            np.sqrt(t1, out=t1)
            t1 *= self._les
            t1 += self._tau0sq
            np.sqrt(t1, out=t1)
            t1 += self._tau0
            np.divide(np.float32(2.0), t1, out=s)               # s_nu = 1 / tau_eff
            pxx_r *= s
            pxy_r *= s
        else:
            pxx_r *= self._s0
            pxy_r *= self._s0
        np.einsum("ij,jn->in", self._g[:, :self._rows], x[:self._rows], out=post)
        for i, (src, dst) in enumerate(self._stream9):          # collide + stream in one pass
            add(h[i, src], post[i, src], out=hn[i, dst])
        np.einsum("ij,jn->in", self._cg, y, out=postg)
        for i, (src, dst) in enumerate(self._stream5):
            np.copyto(yn[i, dst], postg[i, src])
        self._boundaries(self._grid(hn), self._grid(yn[:5]))
        self._p = 1 - p
        self.steps += 1

    def _check(self, u2: NDArray, temp: NDArray) -> None:
        umax = math.sqrt(float(u2.max()))
        tmin, tmax = float(temp.min()), float(temp.max())
        if not (umax <= U_HARD and -0.5 <= tmin and tmax <= 1.5):
            raise ParameterError(
                f"the LBM flame left its stable region at step {self.steps + 1} (max |u| = {umax:.3g} cells/step, "
                f"limit {U_HARD}; temperature in [{tmin:.3g}, {tmax:.3g}]): raise the relaxation time tau or "
                f"the Smagorinsky constant, or lower the flame speed")

    def _bottom(self, f: NDArray, g: NDArray) -> None:
        # Bottom wall, halfway bounce-back (no-slip; zero heat flux for T).
        nx = self.nx
        f[2, 1, 1:nx + 1] = f[4, 0, 1:nx + 1]
        f[5, 1, 1:nx + 1] = f[7, 0, 0:nx]
        f[6, 1, 1:nx + 1] = f[8, 0, 2:nx + 2]
        g[2, 1, 1:nx + 1] = g[4, 0, 1:nx + 1]

    def _top_wall(self, f: NDArray, g: NDArray) -> None:
        nx, ny = self.nx, self.ny
        f[4, ny, 1:nx + 1] = f[2, ny + 1, 1:nx + 1]
        f[7, ny, 1:nx + 1] = f[5, ny + 1, 2:nx + 2]
        f[8, ny, 1:nx + 1] = f[6, ny + 1, 0:nx]
        g[4, ny, 1:nx + 1] = g[2, ny + 1, 1:nx + 1]

    def _side_walls(self, f: NDArray, g: NDArray) -> None:
        # Halfway bounce-back: a population that left toward a wall returns reversed to its cell.
        nx, ny = self.nx, self.ny
        f[1, 1:ny + 1, 1] = f[3, 1:ny + 1, 0]
        f[5, 1:ny + 1, 1] = f[7, 0:ny, 0]
        f[8, 1:ny + 1, 1] = f[6, 2:ny + 2, 0]
        f[3, 1:ny + 1, nx] = f[1, 1:ny + 1, nx + 1]
        f[6, 1:ny + 1, nx] = f[8, 0:ny, nx + 1]
        f[7, 1:ny + 1, nx] = f[5, 2:ny + 2, nx + 1]
        g[1, 1:ny + 1, 1] = g[3, 1:ny + 1, 0]
        g[3, 1:ny + 1, nx] = g[1, 1:ny + 1, nx + 1]

    def _periodic_x(self, f: NDArray, g: NDArray) -> None:
        # What streamed into a ghost column re-enters on the other side (every row, ghost rows included).
        nx = self.nx
        f[[1, 5, 8], :, 1] = f[[1, 5, 8], :, nx + 1]
        f[[3, 6, 7], :, nx] = f[[3, 6, 7], :, 0]
        g[1, :, 1] = g[1, :, nx + 1]
        g[3, :, nx] = g[3, :, 0]

    def _periodic_y(self, f: NDArray, g: NDArray) -> None:
        ny = self.ny
        f[[2, 5, 6], 1, :] = f[[2, 5, 6], ny + 1, :]
        f[[4, 7, 8], ny, :] = f[[4, 7, 8], 0, :]
        g[2, 1, :] = g[2, ny + 1, :]
        g[4, ny, :] = g[4, 0, :]

    def _boundaries(self, f: NDArray, g: NDArray) -> None:
        nx, ny = self.nx, self.ny
        if self.boundary == "open":
            # Pressure boundaries (rho = 1) by non-equilibrium extrapolation from the next cell inward: with
            # the incompressible equilibrium f_eq(1, u) - f_eq(rho, u) = -w_i (rho - 1), so the unknown
            # populations are those of the neighbour minus w_i drho there. Temperature: zero gradient.
            # Order matters: each rule reads a neighbour that is already complete (wall, sides below the
            # top row, wall again, top, then the two top corners from their completed side neighbours).
            w = WEIGHTS.astype(np.float32)

            def extrapolate(dst, src, pops):
                drho = f[(slice(None),) + src].sum(axis=0)
                for i in pops:
                    np.subtract(f[(i,) + src], w[i] * drho, out=f[(i,) + dst])

            self._bottom(f, g)
            rows = slice(1, ny)
            extrapolate((rows, 1), (rows, 2), (1, 5, 8))
            extrapolate((rows, nx), (rows, nx - 1), (3, 6, 7))
            self._bottom(f, g)
            extrapolate((ny, slice(1, nx + 1)), (ny - 1, slice(1, nx + 1)), (4, 7, 8))
            extrapolate((ny, slice(1, 2)), (ny, slice(2, 3)), (1, 5))
            extrapolate((ny, slice(nx, nx + 1)), (ny, slice(nx - 1, nx)), (3, 6))
            g[1, 1:ny + 1, 1] = g[1, 1:ny + 1, 2]
            g[3, 1:ny + 1, nx] = g[3, 1:ny + 1, nx - 1]
            g[4, ny, 1:nx + 1] = g[4, ny - 1, 1:nx + 1]
        elif self.boundary == "channel":
            self._periodic_x(f, g)
            self._top_wall(f, g)
            self._bottom(f, g)
        elif self.boundary == "periodic":
            # x first over every row, ghost rows included, then y over every column: a diagonal population that
            # left through a corner reaches the opposite corner in two wraps.
            self._periodic_x(f, g)
            self._periodic_y(f, g)
        elif self.boundary == "vertical_channel":
            self._periodic_y(f, g)  # first: the side walls then overwrite what the wrap brought from the ghosts
            self._side_walls(f, g)
        else:
            self._side_walls(f, g)
            self._top_wall(f, g)
            self._bottom(f, g)
        # Ghost cells (and the alignment padding after the last row) back to rest, h = 0 and T = 0: they are
        # collided with the interior and must stay harmless.
        for a in (f, g):
            a[:, 0, :] = 0.0
            a[:, ny + 1, :] = 0.0
            a[:, :, 0] = 0.0
            a[:, :, nx + 1] = 0.0
        for a in (self._h[1 - self._p], self._y[1 - self._p][:5]):
            a[:, self.cells:] = 0.0
