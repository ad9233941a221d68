"""Auto size (model only what a scene needs) and the speed-vs-error report."""

import dataclasses
import math

import pytest

from ldrm_addon import report
from ldrm_addon.autosize import SIZE_STEP, choose_size, measure_error
from ldrm_addon.params import LdrmParams

TOL = 1e-3


@pytest.fixture(scope="module")
def chosen():
    return choose_size(LdrmParams(), TOL)


def test_auto_size_meets_the_tolerance_and_is_near_the_smallest(chosen):
    size, reasons = chosen
    assert measure_error(LdrmParams(), size)["max"] <= TOL
    smaller = size - 2 * SIZE_STEP
    assert measure_error(LdrmParams(), smaller)["max"] > TOL, "a clearly smaller map would also have done"
    assert reasons["limited_by"] == "tolerance" and str(size) in reasons["summary"]


def test_finer_noise_needs_a_bigger_map(chosen):
    size, _ = chosen
    finer, _ = choose_size(dataclasses.replace(LdrmParams(), frequency=3.0), TOL)
    assert finer > size * 1.5


def test_scene_that_cannot_show_detail_caps_the_size(chosen):
    size, _ = chosen
    capped, reasons = choose_size(LdrmParams(), TOL, pixel_angle=0.05)
    assert capped == SIZE_STEP * math.ceil((math.pi / 2) / 0.05 / SIZE_STEP) < size
    assert reasons["limited_by"] == "scene" and "camera pixel" in reasons["summary"]


def test_uniform_map_needs_the_smallest_size():
    size, _ = choose_size(dataclasses.replace(LdrmParams(), contrast=0.0), TOL)
    assert size == 8


def test_bad_tolerance_is_refused():
    from ldrm_addon.errors import ParameterError

    for bad in (0.0, float("nan"), 2.0):
        with pytest.raises(ParameterError, match="tolerance"):
            choose_size(LdrmParams(), bad)


def test_quick_report_writes_table_csv_markdown_and_plot(tmp_path, capsys):
    res = report.run(tmp_path, quick=True, include_flame=False)
    rows = res["ldrm"]
    assert {(r["octaves"], r["size"]) for r in rows} == {(o, s) for o in report.QUICK_OCTAVES
                                                         for s in report.QUICK_SIZES}
    for oc in report.QUICK_OCTAVES:
        errs = [r["max_error"] for r in sorted(rows, key=lambda r: r["size"]) if r["octaves"] == oc]
        assert all(b < a / 2.5 for a, b in zip(errs, errs[1:])), "bilinear error should fall ~4x per doubling"
    assert (tmp_path / "ldrm_speed_error.csv").read_text().count("\n") == len(rows) + 1
    assert "| octaves |" in (tmp_path / "ldrm_speed_error.md").read_text()
    from ldrm_addon.imageio import read_image

    img = read_image(tmp_path / "ldrm_speed_error.png")
    assert img.shape[0] > 300 and img.std() > 0.05
    assert "max error" in capsys.readouterr().out


def test_sizes_over_the_memory_limit_are_left_out_with_the_reason(monkeypatch):
    monkeypatch.setenv("LDRM_MAX_MEMORY_GB", "0.001")   # 1 MB: a 16-texel map fits, a 64-texel one does not
    skipped = []
    rows = report.ldrm_rows((16, 64), (1,), frames=1, samples=100, skipped=skipped)
    assert [r["size"] for r in rows] == [16]
    assert len(skipped) == 1 and "face size 64" in skipped[0] and "LDRM_MAX_MEMORY_GB" in skipped[0]


def test_cli_size_auto_picks_and_records_the_size(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    from ldrm_addon.autosize import choose_size

    root = Path(__file__).resolve().parents[2]
    run = lambda *a: subprocess.run([sys.executable, "-m", "ldrm_addon", "bake-ldrm", "--frames", "1-1",  # noqa: E731
                                     "--quiet", *map(str, a)], cwd=root, capture_output=True, text=True, timeout=120)
    r = run("--out", tmp_path / "a", "--size", "auto", "--tolerance", 3e-3)
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "a" / "manifest.json").read_text())
    want, _ = choose_size(LdrmParams(), 3e-3)
    assert m["parameters"]["size"] == m["auto_size"]["size"] == want
    assert m["auto_size"]["accuracy_max_error"] <= 3e-3 and m["auto_size"]["limited_by"] == "tolerance"
    r = run("--out", tmp_path / "b", "--size", "big")
    assert r.returncode == 2 and "'auto'" in r.stderr
