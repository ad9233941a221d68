"""The same flame on another lattice (flame_size.rescale), the lattice a scene needs (choose_height) and the flame
part of the speed-vs-error report."""

import dataclasses
import math

import numpy as np
import pytest

from ldrm_addon import flame_report, lbm
from ldrm_addon.errors import ParameterError
from ldrm_addon.flame import CLASSIC_RISE, FlameParams
from ldrm_addon.flame_size import MAX_HEIGHT, choose_height, min_height, rescale

TORCH = flame_report.design_flame()          # classic, 64 x 128, 2 steps per frame
LBM = dataclasses.replace(FlameParams(), model="lbm")


def test_rescale_to_the_same_height_is_the_same_flame():
    assert rescale(TORCH, TORCH.height) is TORCH


@pytest.mark.parametrize("k", [0.5, 2.0, 4.0])
def test_classic_rescale_keeps_the_flame_in_sprite_units(k):
    q = rescale(TORCH, int(TORCH.height * k))
    assert (q.width, q.height) == (TORCH.width * k, TORCH.height * k)
    assert q.radius / q.height == pytest.approx(TORCH.radius / TORCH.height)
    assert q.turbulence / q.height == pytest.approx(TORCH.turbulence / TORCH.height)
    # heat rises the same fraction of the sprite per frame (Listing 1: 3/4 cell per step) ...
    assert CLASSIC_RISE * q.steps_per_frame / q.height == pytest.approx(
        CLASSIC_RISE * TORCH.steps_per_frame / TORCH.height)
    # ... and keeps the same fraction of itself per sprite height risen, so the flame keeps its height
    per_height = lambda p: p.life ** (p.height / CLASSIC_RISE)  # noqa: E731
    assert per_height(q) == pytest.approx(per_height(TORCH), rel=1e-9)
    assert q.margin >= TORCH.margin * k and q.warmup == TORCH.warmup and q.heat == TORCH.heat


@pytest.mark.parametrize("k", [0.5, 2.0])
def test_lbm_rescale_keeps_mach_reynolds_peclet_and_rates_per_frame(k):
    q = rescale(LBM, int(LBM.height * k))
    assert q.lbm_steps_per_frame == LBM.lbm_steps_per_frame * k
    nu = lambda p: (p.lbm_tau - 0.5) / 3.0  # noqa: E731  lattice viscosity (D2Q9)
    assert q.lbm_speed == pytest.approx(LBM.lbm_speed)                         # Mach
    re = lambda p: p.lbm_speed * p.height / nu(p)  # noqa: E731
    assert re(q) == pytest.approx(re(LBM))                                     # Reynolds
    pe = lambda p: p.lbm_speed * p.height / p.lbm_diffusivity  # noqa: E731
    assert pe(q) == pytest.approx(pe(LBM))                                     # Peclet
    per_frame = lambda p, c: (1 - c) ** p.lbm_steps_per_frame  # noqa: E731
    assert per_frame(q, q.lbm_cooling) == pytest.approx(per_frame(LBM, LBM.lbm_cooling))
    assert per_frame(q, q.lbm_source_rate) == pytest.approx(per_frame(LBM, LBM.lbm_source_rate))


def test_lbm_too_coarse_for_its_viscosity_is_refused_with_the_height_that_works():
    floor = min_height(LBM)
    # tau - 1/2 = 0.005 at 256 px falls under the 0.001 limit below 256 / 5 = 51.2 px; at 56 px the steps round
    # up from 5.25 to 6, which lowers tau - 1/2 to 0.00096: 64 px is the first that works
    assert floor == 64 and rescale(LBM, floor).lbm_diffusivity == lbm.KAPPA_MIN
    rescale(LBM, floor)
    with pytest.raises(ParameterError, match=f"use {floor} px or more"):
        rescale(LBM, floor - 8)


def test_classic_floor_is_one_step_per_frame():
    assert min_height(TORCH) == TORCH.height // TORCH.steps_per_frame
    assert rescale(TORCH, 32).steps_per_frame == 1  # below the floor the flame would rise too fast


def test_choose_height_follows_the_screen_within_the_model_and_the_cap():
    h, r = choose_height(TORCH, 200.3)
    assert h == 208 and r["limited_by"] == "screen" and "200 px tall on screen" in r["summary"]
    assert r["size"] == [104, 208]
    h, r = choose_height(TORCH, 10.0)
    assert h == min_height(TORCH) and r["limited_by"] == "model" and "one simulation step" in r["summary"]
    h, r = choose_height(TORCH, 1e5)
    assert h == MAX_HEIGHT and r["limited_by"] == "cap"
    h, r = choose_height(TORCH, None)
    assert h == TORCH.height and r["limited_by"] == "not seen"
    assert choose_height(TORCH, 100.0, oversample=2.0)[0] == 200


@pytest.mark.parametrize("bad", [math.nan, math.inf, -1.0])
def test_choose_height_refuses_bad_screen_sizes(bad):
    with pytest.raises(ParameterError, match="sprite height on screen"):
        choose_height(TORCH, bad)


def test_resample_is_bilinear_with_aligned_centres():
    img = np.tile(np.arange(4, dtype=np.float64), (2, 1))      # value = column index
    up = flame_report.resample(img, (4, 8))
    centres = (np.arange(8) + 0.5) / 2 - 0.5                    # new cell centres in old column units
    assert up.shape == (4, 8)
    assert np.allclose(up[:, 1:7], centres[1:7]) and np.allclose(up[:, [0, 7]], [0.0, 3.0])  # edges clamp
    assert np.array_equal(flame_report.resample(img, img.shape), img)


def test_rescaled_flames_converge_and_beat_naive_resizing():
    # Measured (96 frames): shape RMS error against 128 px 0.156 (32 px), 0.051 (64 px); noise floor 0.002.
    ref = flame_report.flame_stats(TORCH, 96)
    errs = [flame_report._compare(flame_report.flame_stats(rescale(TORCH, h), 96), ref) for h in (32, 64)]
    assert errs[1]["mean_rms"] < 0.6 * errs[0]["mean_rms"]
    assert 0.7 < errs[1]["power_ratio"] < 1.0
    # resizing the lattice without rescaling the flame (lattice-unit radii, steps and life) is far off
    naive = dataclasses.replace(TORCH, width=32, height=64, design_width=0, design_height=0)
    bad = flame_report._compare(flame_report.flame_stats(naive, 96), ref)
    assert bad["mean_rms"] > 2 * errs[1]["mean_rms"]


def test_quick_flame_report_rows_and_plot(tmp_path, capsys):
    from ldrm_addon import report
    from ldrm_addon.imageio import read_image

    res = report.run(tmp_path, quick=True)
    rows = res["flame"]
    assert [r["size"] for r in rows] == ["16x32", "32x64", "64x128 (ref)", "64x128 seed+1"]
    assert [r["same_flame"] for r in rows[:2]] == ["no", "yes"]
    floor = rows[-1]["mean_rms"]
    assert 0 < floor < rows[1]["mean_rms"] < rows[0]["mean_rms"]
    assert all(r["frame_ms"] > 0 and np.isfinite(r["mean_max"]) for r in rows)
    assert (tmp_path / "flame_speed_error.csv").read_text().count("\n") == len(rows) + 1
    img = read_image(tmp_path / "flame_speed_error.png")
    assert img.std() > 0.05
    assert "Flame lattice" in capsys.readouterr().out


def test_cli_lattice_height_bakes_the_rescaled_flame(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    run = lambda *a: subprocess.run([sys.executable, "-m", "ldrm_addon", "bake-flame", "--frames", "1-1", "--quiet",  # noqa: E731
                                     "--width", "32", "--height", "64", *map(str, a)], cwd=root,
                                    capture_output=True, text=True, timeout=120)
    r = run("--out", tmp_path / "a", "--lattice-height", 128)
    assert r.returncode == 0, r.stderr
    got = json.loads((tmp_path / "a" / "manifest.json").read_text())["parameters"]
    want = rescale(FlameParams(width=32, height=64), 128).to_dict()
    assert got == pytest.approx(want) and (got["width"], got["height"]) == (64, 128)
    r = run("--out", tmp_path / "b", "--model", "lbm", "--lattice-height", 8)  # tau - 1/2: 0.005 / 8 < 0.001
    assert r.returncode == 2 and "use" in r.stderr and "px or more" in r.stderr


def test_the_coarsest_rescaled_lbm_runs_stably_at_its_limit():
    """At min_height the rescaled LBM sits next to its stability limit (tau just above 0.501): 3,000 steps with
    the source forced to full heat stay finite and bounded."""
    from ldrm_addon.flame import LbmFire

    q = dataclasses.replace(rescale(LBM, min_height(LBM)), lbm_source_rate=1.0)
    assert lbm.TAU_MIN <= q.lbm_tau < lbm.TAU_MIN + 5e-4
    fire = LbmFire(q)
    fire.advance(3000)
    t = fire.solver.temperature()
    ux, uy = fire.solver.velocity()
    speed = np.sqrt(ux ** 2 + uy ** 2)
    print(f"tau {q.lbm_tau:.5f}: T in [{t.min():.3f}, {t.max():.3f}], max |u| {speed.max():.3f}")
    assert np.isfinite(t).all() and np.isfinite(speed).all()
    assert -0.5 <= t.min() and t.max() <= 1.5 and speed.max() <= 0.35
    assert fire.image().max() > 0.5  # and it is a flame, not a dead field


@pytest.mark.parametrize("model", ["classic", "lbm"])
def test_every_height_from_the_floor_to_the_cap_works(model):
    # The default LBM speed is the solver's maximum: a lattice whose steps rounded down would exceed it.
    design = LBM if model == "lbm" else TORCH
    for h in range(min_height(design), MAX_HEIGHT + 1, 8):
        q = rescale(design, h)
        assert q.height == h and q.frame_steps >= 1
        if model == "lbm":
            assert q.lbm_speed <= lbm.U_MAX and q.lbm_tau >= lbm.TAU_MIN
