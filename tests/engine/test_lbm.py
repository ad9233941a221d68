"""Tests of ldrm_addon.lbm, the D2Q9 MRT + Smagorinsky flow with a D2Q5 temperature: conservation, the physics it
claims (viscosity, Guo forcing, bounded temperature), the hard cases (tau near 1/2, the strongest source, buoyancy
at the Mach limit) and the stable-region checks."""

import math

import numpy as np
import pytest

from ldrm_addon import lbm
from ldrm_addon.errors import ParameterError
from ldrm_addon.lbm import (CX, CY, TAU_MIN, U_HARD, U_MAX, WEIGHTS, WEIGHTS5, LbmSolver, buoyancy_for_speed,
                            exact_sum_float32)

# Mass in a closed box: bounce-back returns every population, the collision conserves the zeroth moment, so only
# float32 round-off remains (measured: 3e-9 relative after 10,000 heated steps). The required bound:
TOL_MASS = 1e-5
# Shear-wave decay against exp(-nu k^2 t): second-order lattice error at k = pi / 32, measured 0.1 %.
TOL_VISCOSITY = 5e-3
# Hydrostatic balance c_s^2 grad(rho) = F: measured 5e-5 relative (Guo forcing, incompressible equilibrium;
# the rest is the fit over 32 cells and the 3000 steps of settling).
TOL_HYDROSTATIC = 1e-3
# The D2Q5 temperature is clipped to [0, 1] before every collision; streaming afterwards may over- and undershoot
# by the lattice's dispersion (measured in the hard case: -0.03 and 1.29 at tau_T = 0.503): "bounded" is this
# band around [0, 1] (images are clipped to [0, 1]).
T_BAND = 0.5
# Convergence order of the validation flows (Taylor-Green vortex decay, force-driven Poiseuille flow) over three
# grids, each twice as fine: second order expected, measured 2.00 and 2.00 (and the errors themselves,
# relative L2 of the velocity: Taylor-Green 2.1e-2, 5.2e-3, 1.3e-3 at N = 16, 32, 64; Poiseuille 1.9e-2, 4.8e-3,
# 1.2e-3 at W = 8, 16, 32, the halfway bounce-back wall's O(dx^2) slip).
ORDER_MIN, ORDER_MAX = 1.9, 2.1
# Heat in a closed box without sources or cooling: conserved but for float32 round-off, a random walk of about
# eps32 * sqrt(steps) = 6e-8 * 63 = 3.8e-6 of the heat after 4,000 steps. Measured |change| 3.5e-7 on one machine
# and 4.1e-6 on another (numpy's SIMD summation order differs between CPUs). Before the D2Q5 weights summed to 1
# exactly in float32 it grew by 3e-8 of the heat per step (1.2e-4 after 4,000 steps, +5.9e-4 after 20,000): 6x
# this bound.
TOL_HEAT = 2e-5


def heat_box(s: LbmSolver, rate=1.0, cx=None, w=8, h=5):
    cx = s.nx // 2 if cx is None else cx
    s.relax_temperature(slice(1, 1 + h), slice(cx - w // 2, cx + w // 2), np.float32(rate))


def assert_bounded(s: LbmSolver):
    t = s.temperature()
    ux, uy = s.velocity()
    assert np.isfinite(s.populations).all() and np.isfinite(t).all()
    assert float(np.hypot(ux, uy).max()) <= U_HARD
    assert -T_BAND <= float(t.min()) and float(t.max()) <= 1 + T_BAND


def shear_wave(s: LbmSolver, amplitude=0.01):
    """Equilibrium populations of u_x(y) = A sin(pi (y + 1/2) / ny): the slowest mode of a channel."""
    y = np.arange(s.ny) + 0.5
    ux = amplitude * np.sin(np.pi * y / s.ny)[:, None] * np.ones((1, s.nx))
    cu = CX[:, None, None] * ux[None]
    h = WEIGHTS[:, None, None] * (3 * cu + 4.5 * cu ** 2 - 1.5 * ux[None] ** 2)
    s._grid(s._h[s._p])[:, 1:-1, 1:-1] = h
    return np.sin(np.pi * y / s.ny)


# ---------------------------------------------------------------------------------------------- conservation
@pytest.mark.parametrize("tau", [TAU_MIN, 0.6])
def test_mass_is_conserved_in_a_closed_box(tau):
    s = LbmSolver(32, 64, tau=tau, smagorinsky=0.1, buoyancy=buoyancy_for_speed(U_MAX, 64), diffusivity=0.002,
                  cooling=0.001, boundary="closed")
    m0 = s.mass()
    for k in range(5000):
        heat_box(s, cx=12 + k % 7)  # a jittered source keeps the convection going
        s.step()
    ux, uy = s.velocity()
    assert float(np.hypot(ux, uy).max()) > 0.02  # the box really convects
    assert abs(s.mass() - m0) / m0 < TOL_MASS


def test_mass_is_conserved_in_a_channel():
    s = LbmSolver(48, 24, tau=0.55, smagorinsky=0.0, boundary="channel")
    shear_wave(s, 0.05)
    m0 = s.mass()
    s.step(2000)
    assert abs(s.mass() - m0) / m0 < TOL_MASS


def test_rest_stays_at_rest():
    s = LbmSolver(16, 16, tau=0.7, buoyancy=1e-4, boundary="closed")
    s.step(50)
    rest = np.broadcast_to(WEIGHTS.astype(np.float32)[:, None, None], s.populations.shape)
    assert np.array_equal(s.populations, rest)  # exactly: h = f - w stays 0
    assert not s.temperature().any()


# ---------------------------------------------------------------------------------------------- physics
@pytest.mark.parametrize("tau", [0.52, 0.6, 0.8])
def test_viscosity_from_shear_wave_decay(tau):
    s = LbmSolver(64, 32, tau=tau, smagorinsky=0.0, boundary="channel")
    mode = shear_wave(s)
    nu, k = (tau - 0.5) / 3, math.pi / s.ny
    n = int(0.5 / (nu * k * k))  # decay to exp(-1/2)
    a0 = float(s.velocity()[0][:, 10] @ mode)
    s.step(n)
    a1 = float(s.velocity()[0][:, 10] @ mode)
    assert a1 / a0 == pytest.approx(math.exp(-nu * k * k * n), rel=TOL_VISCOSITY)


def test_uniform_buoyancy_is_balanced_by_pressure():
    """Guo forcing in a closed box at uniform temperature: no flow, c_s^2 d(rho)/dy = F_y."""
    b = 2e-5
    s = LbmSolver(16, 48, tau=0.8, smagorinsky=0.0, buoyancy=b, diffusivity=0.05, boundary="closed")
    s.relax_temperature(slice(0, 48), slice(0, 16), np.float32(1.0))
    s.step(3000)
    ux, uy = s.velocity()
    assert float(np.abs(ux).max()) < 1e-5 and float(np.abs(uy + b / 2).max()) < 1e-5  # u = j + F/2 = 0
    rho = s.density()[8:40, 8].astype(np.float64)
    slope = np.polyfit(np.arange(rho.size), rho, 1)[0]
    assert slope / 3 == pytest.approx(b * float(s.temperature().mean()), rel=TOL_HYDROSTATIC)


def test_relax_temperature_never_overshoots_its_target():
    s = LbmSolver(16, 16, tau=0.6)
    for _ in range(5):
        s.relax_temperature(slice(2, 6), slice(2, 6), np.float32(1.0), target=0.75)
    t = s.temperature()
    assert float(t.max()) == pytest.approx(0.75, abs=1e-6)
    assert float(t[0].max()) == 0.0


def test_a_hot_bubble_rises():
    s = LbmSolver(48, 96, tau=0.52, buoyancy=buoyancy_for_speed(0.15, 96), cooling=0.0, boundary="open",
                  sponge=16)
    for _ in range(600):
        heat_box(s)  # rows 1-5
        s.step()
    rows, centroids = np.arange(s.ny), []
    for _ in range(3):
        s.step(500)
        t = s.temperature()
        centroids.append(float((t.sum(axis=1) * rows).sum() / t.sum()))
    assert centroids[0] < centroids[1] < centroids[2] and centroids[2] > 18  # measured 10.6, 16.2, 21.0
    assert float(s.velocity()[1].max()) > 0.02


def test_runs_are_deterministic():
    def run():
        s = LbmSolver(24, 40, tau=0.51, buoyancy=buoyancy_for_speed(0.1, 40), boundary="open", sponge=8)
        for k in range(300):
            heat_box(s, cx=10 + k % 3)
            s.step()
        return s.populations, s.temperature()
    (f1, t1), (f2, t2) = run(), run()
    assert f1.tobytes() == f2.tobytes() and t1.tobytes() == t2.tobytes()


# ---------------------------------------------------------------------------------------------- hard cases
@pytest.mark.parametrize("boundary", ["open", "closed"])
def test_hard_case_tau_near_half_strong_source_10000_steps(boundary):
    """tau at its minimum (0.5 + 1e-3), the strongest source (T set to 1 every step) and buoyancy at the
    Mach limit, 10,000 steps at 32 x 64: finite and bounded throughout, with and without the open boundaries."""
    s = LbmSolver(32, 64, tau=TAU_MIN, smagorinsky=0.1, buoyancy=buoyancy_for_speed(U_MAX, 64),
                  diffusivity=lbm.KAPPA_MIN, cooling=0.0005, boundary=boundary, sponge=8 if boundary == "open" else 0,
                  check_every=16)
    for k in range(10_000):
        heat_box(s, rate=1.0, cx=13 + (k * 7) % 6, w=10)
        s.step()
        if k % 2500 == 0:
            assert_bounded(s)
    assert_bounded(s)
    assert float(np.abs(s.velocity()[1]).max()) > 0.05  # it is a real, violent flow


def test_instability_is_reported_not_propagated():
    """A flow driven far outside the stable region stops with a clear error before any NaN appears."""
    s = LbmSolver(16, 16, tau=TAU_MIN, smagorinsky=0.0, boundary="closed", check_every=1)
    y = np.arange(16)[:, None]
    ux = 0.45 * np.sign(np.sin(2 * np.pi * (y + 0.5) / 16)) * np.ones((1, 16))
    cu = CX[:, None, None] * ux[None]
    s._grid(s._h[s._p])[:, 1:-1, 1:-1] = WEIGHTS[:, None, None] * (3 * cu + 4.5 * cu ** 2 - 1.5 * ux[None] ** 2)
    with pytest.raises(ParameterError, match="stable region.*raise the relaxation time"):
        s.step(100)
    assert np.isfinite(s.populations).all()


# ---------------------------------------------------------------------------------------------- validation
@pytest.mark.parametrize("kwargs, match", [
    ({"tau": 0.5}, r"tau must be >= 0.501"),
    ({"tau": TAU_MIN - 1e-6}, r"tau must be >= 0.501"),
    ({"tau": float("nan")}, "finite"),
    ({"tau": float("inf")}, "finite"),
    ({"diffusivity": 0.0}, "diffusivity must be >= 0.001"),
    ({"buoyancy": -1e-5}, "buoyancy must be >= 0"),
    ({"buoyancy": buoyancy_for_speed(U_MAX * 1.01, 64)}, "Mach 0.35.*lower the buoyancy"),
    ({"smagorinsky": -0.1}, "smagorinsky"),
    ({"cooling": 0.9}, "cooling"),
    ({"boundary": "wrap"}, "boundary must be"),
    ({"body_force": 0.1}, "body_force must be <= 0.01"),
    ({"nx": 3}, "nx must be >= 4"),
    ({"ny": 0}, "ny must be >= 4"),
    ({"nx": 2.5}, "whole number"),
])
def test_parameters_outside_the_stable_region_are_refused(kwargs, match):
    args = {"nx": 32, "ny": 64, **kwargs}
    with pytest.raises(ParameterError, match=match):
        LbmSolver(args.pop("nx"), args.pop("ny"), **args)


def test_tau_minimum_itself_is_accepted():
    assert LbmSolver(8, 8, tau=TAU_MIN).tau == TAU_MIN


def test_memory_limit_is_checked_before_allocating():
    with pytest.raises(ParameterError, match=r"MiB.*limit; lower the width or height"):
        LbmSolver(4096, 4096, tau=0.6)


def test_buoyancy_for_speed_is_the_free_fall_bound():
    b = buoyancy_for_speed(0.1, 200)
    assert math.sqrt(2 * b * 200) == pytest.approx(0.1)


# ---------------------------------------------------------------------------------------------- validation flows
def taylor_green_error(n, tau=0.8, u0=0.04):
    """Relative L2 velocity error of the Taylor-Green vortex on an n x n periodic grid after it decayed to
    exp(-1/2), in diffusive scaling (tau fixed, speed ~ 1/n, steps ~ n^2)."""
    s = LbmSolver(n, n, tau=tau, smagorinsky=0.0, boundary="periodic")
    k = 2 * math.pi / n
    y, x = np.mgrid[0:n, 0:n] + 0.5
    u = u0 * 16 / n
    ux, uy = -u * np.cos(k * x) * np.sin(k * y), u * np.sin(k * x) * np.cos(k * y)
    s.set_equilibrium(ux, uy, -0.75 * u ** 2 * (np.cos(2 * k * x) + np.cos(2 * k * y)))  # drho = p / c_s^2
    nu = (tau - 0.5) / 3
    steps = int(round(0.5 / (2 * nu * k * k)))
    s.step(steps)
    decay = math.exp(-2 * nu * k * k * steps)
    vx, vy = s.velocity()
    return math.sqrt(float(((vx - ux * decay) ** 2 + (vy - uy * decay) ** 2).sum()
                           / ((ux * decay) ** 2 + (uy * decay) ** 2).sum()))


def poiseuille_error(w, tau=1.2, u_max=0.02):
    """Relative L2 error of the steady profile u_y(x) = F x (w - x) / (2 nu) between walls w cells apart, driven by
    the body force F, started from the exact profile and run for 8 e-folds of its slowest mode."""
    nu = (tau - 0.5) / 3
    force = 8 * nu * u_max / w ** 2
    s = LbmSolver(w, 4, tau=tau, smagorinsky=0.0, boundary="vertical_channel", body_force=force)
    x = np.arange(w) + 0.5
    exact = force / (2 * nu) * x * (w - x)
    s.set_equilibrium(0.0, exact)
    s.step(int(8 * w * w / (math.pi ** 2 * nu)))
    uy = s.velocity()[1].astype(np.float64) + force / 2  # u = j + F / 2
    assert np.abs(uy - uy[0]).max() == 0.0  # uniform along the periodic direction
    return math.sqrt(float(((uy[0] - exact) ** 2).sum() / (exact ** 2).sum()))


@pytest.mark.parametrize("flow, sizes", [(taylor_green_error, (16, 32, 64)), (poiseuille_error, (8, 16, 32))])
def test_validation_flows_converge_at_second_order(flow, sizes):
    errors = [flow(n) for n in sizes]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(ORDER_MIN <= q <= ORDER_MAX for q in orders), (errors, orders)
    assert errors[-1] < 2e-3


def test_periodic_box_conserves_mass_and_momentum():
    s = LbmSolver(24, 20, tau=0.7, smagorinsky=0.1, boundary="periodic")
    r = np.random.default_rng(3)
    s.set_equilibrium(0.02 * r.standard_normal((20, 24)), 0.02 * r.standard_normal((20, 24)))
    m0, p0 = s.mass(), [float(v.sum(dtype=np.float64)) for v in s.velocity()]
    s.step(500)
    assert abs(s.mass() - m0) / m0 < TOL_MASS
    np.testing.assert_allclose([float(v.sum(dtype=np.float64)) for v in s.velocity()], p0, rtol=0, atol=1e-4)


def test_set_equilibrium_checks_its_fields():
    s = LbmSolver(8, 6, tau=0.6)
    s.set_equilibrium(0.01, -0.02, 0.001, temperature=0.25)
    ux, uy = s.velocity()
    np.testing.assert_allclose(ux, 0.01, atol=1e-7)
    np.testing.assert_allclose(uy, -0.02, atol=1e-7)
    np.testing.assert_allclose(s.density(), 1.001, atol=1e-6)
    np.testing.assert_allclose(s.temperature(), 0.25, atol=1e-7)
    for kwargs, match in [(dict(ux=np.zeros((5, 8)), uy=0.0), "broadcast"),
                          (dict(ux=np.nan, uy=0.0), "finite"),
                          (dict(ux=0.5, uy=0.0), "stable region"),
                          (dict(ux=0.0, uy=0.0, temperature=np.inf), "finite")]:
        with pytest.raises(ParameterError, match=match):
            s.set_equilibrium(**kwargs)


def test_float32_d2q5_weights_sum_to_one_exactly():
    for total in (1.0, 1 - 0.0005, np.float32(1 - 1 / (0.5 + 3 * 0.002))):
        w = exact_sum_float32(WEIGHTS5, total)
        assert w.dtype == np.float32 and float(w.astype(np.float64).sum()) == float(np.float32(total))
        np.testing.assert_allclose(w, WEIGHTS5 * float(total), rtol=1e-6)
    assert float(WEIGHTS5.astype(np.float32).astype(np.float64).sum()) - 1 == pytest.approx(2.98e-8, rel=1e-3)


@pytest.mark.parametrize("buoyancy", [0.0, buoyancy_for_speed(0.1, 64)])
def test_heat_is_conserved_without_sources_or_cooling(buoyancy):
    s = LbmSolver(32, 64, tau=0.6, smagorinsky=0.1, buoyancy=buoyancy, diffusivity=0.01, boundary="closed")
    y, x = np.mgrid[0:64, 0:32]
    s.set_equilibrium(0.0, 0.0, temperature=0.5 + 0.3 * np.sin(2 * np.pi * x / 32) * np.cos(np.pi * y / 64))
    h0 = s.heat()
    s.step(4000)
    t = s.temperature()
    assert 0.0 < float(t.min()) and float(t.max()) < 1.0  # no clipping, which would change the heat by design
    assert abs(s.heat() - h0) / h0 < TOL_HEAT


def test_cooling_is_discrete_geometric_decay():
    """Uniform temperature, no flow: T_n = (1 - k)^n T_0 exactly as the step applies it (not exp(-k n))."""
    k = 0.01
    s = LbmSolver(8, 8, tau=0.6, cooling=k, boundary="periodic")
    s.set_equilibrium(0.0, 0.0, temperature=0.8)
    s.step(100)
    t = float(s.temperature().mean())
    assert t == pytest.approx(0.8 * (1 - k) ** 100, rel=1e-5)
    assert t / (0.8 * math.exp(-k * 100)) == pytest.approx(0.99501, abs=1e-4)  # 0.5 % below exp(-k t)
