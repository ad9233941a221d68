"""Tests of ldrm_addon.flame: Listing 1 in float32 against a literal reading of the shader and against the 8-bit
demo-scene arithmetic, the edges (no heat sinks), sequences (warm-up, reproducibility, chunks, the loop seam),
colour and alpha conventions of the files, the manifest, parameter checks and the command line."""

import dataclasses
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ldrm_addon import flame
from ldrm_addon.blackbody import BlackbodyTable
from ldrm_addon.errors import ParameterError
from ldrm_addon.flame import (ClassicFire, FlameParams, FlameSequence, bake_flame, flame_rgba, hash_uniform,
                              srgb_encode)
from ldrm_addon.imageio import read_image

oiio = pytest.importorskip("OpenImageIO")

ROOT = Path(__file__).resolve().parents[2]
# float32 against a float64 reading of the same rule, after 400 steps of heat in [0, 1]: round-off only
# (measured 2.6e-7), plus the FLOOR (2^-24) ClassicFire clamps to.
TOL_FLOAT = 1e-5
# Half floats: 11 significant bits.
TOL_HALF = 2.0 ** -11
# Translation invariance / reflecting walls: the same flame anywhere in the lattice holds the same heat to
# float32 round-off (measured 7e-8 of the peak).
TOL_SHIFT = 1e-5
# Loop seam: the last -> first difference within 1.5x the median frame-to-frame difference (the required bound).
SEAM_FACTOR = 1.5
# Listing 1 as written, lengths in the sprite's own pixels, no edge fade: the mechanism tests' flame.
LISTING = dict(sway=0.0, design_width=0, design_height=0, edge_fade=0.0)
SMALL = dict(width=64, height=96, radius=6.0, turbulence=3.0, heat=0.5, life=0.985, source_y=0.12, **LISTING)


def sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ---------------------------------------------------------------------------------------------- Listing 1
def listing1_literal(p: FlameParams, fire: ClassicFire, steps: int) -> np.ndarray:
    """Listing 1 read literally, one fragment at a time, in float64, on the W x H texture (y up): fragment
    coordinates are pixel centres (x, y) = (i + 0.5, j + 0.5) of a sampler2DRect. The source centres (a, b)
    come from ``fire`` (the jitter is ours, not the shader's rand())."""
    w, h = p.width, p.height
    tex = np.zeros((h, w))
    r2 = p.radius ** 2
    for step in range(steps):
        a, b = fire.source.centre(step)
        new = np.zeros_like(tex)
        for j in range(h):
            for i in range(w):
                x, y = i + 0.5, j + 0.5
                if not (x >= 1 and x < w - 2 and y >= 3 and y < h - 1):
                    continue
                data = 0.0
                if a - p.radius <= x < a + p.radius and b - p.radius <= y < b + p.radius:
                    f = (x - a) ** 2 + (y - b) ** 2
                    if f < r2:
                        data = tex[j, i] + p.heat * (1 - f / r2)
                data += tex[j + 1, i] + tex[j - 1, i - 1] + tex[j - 1, i + 1] + tex[j - 2, i]
                new[j, i] = min(max(data * p.life / 4.0, 0.0), 1.0)
        tex = new
    return tex


def test_classic_is_listing1():
    """ClassicFire(edges="listing") is Listing 1 cell for cell; its image is the texture flipped, since
    OpenImageIO's row 0 is the top and the texture's y points up."""
    p = FlameParams(width=20, height=28, radius=4.0, turbulence=2.0, heat=0.7, life=0.99, source_y=0.3, **LISTING,
                    margin=0)
    fire = ClassicFire(p, edges="listing")
    fire.advance(30)
    ref = listing1_literal(p, ClassicFire(p, edges="listing"), 30)
    assert ref.max() > 0.5
    np.testing.assert_allclose(fire.image(), ref[::-1], atol=TOL_FLOAT)


def test_flames_rise_in_the_image():
    img = FlameSequence(FlameParams(**SMALL)).heat(1)
    src_row = SMALL["height"] - 1 - int(SMALL["source_y"] * SMALL["height"])  # row 0 is the top
    rows = np.arange(img.shape[0])[:, None]
    assert img[:src_row - 12].sum() > 5 * img[src_row + 8:].sum()  # heat above the source, little below
    assert float((img * rows).sum() / img.sum()) < src_row - 5


def float64_rule(p, fire, steps):
    """Listing 1 vectorised in float64 on the texture (reference for the float32 lattice)."""
    w, h = p.width, p.height
    t = np.zeros((h, w))
    area = np.zeros((h, w), bool)
    area[3:h - 1, 1:w - 2] = True
    for k in range(steps):
        new = np.zeros_like(t)
        new[3:h - 1, 1:w - 2] = t[4:h, 1:w - 2] + t[2:h - 2, 0:w - 3] + t[2:h - 2, 2:w - 1] + t[1:h - 3, 1:w - 2]
        rows, cols, fall = fire.source.stamp(k)
        fall = fall.astype(np.float64)
        new[rows, cols] += np.where((fall > 0) & area[rows, cols], t[rows, cols] + p.heat * fall, 0.0)
        t = np.clip(new * p.life / 4.0, 0.0, 1.0)
    return t


def uint8_rule(p, fire, steps):
    """The same rule as the 1990s demo scene computed it: 8-bit heat, integer sums, integer division."""
    w, h = p.width, p.height
    t = np.zeros((h, w), np.uint8)
    area = np.zeros((h, w), bool)
    area[3:h - 1, 1:w - 2] = True
    life = int(round(p.life * 256))
    for k in range(steps):
        s = t.astype(np.int32)
        new = np.zeros((h, w), np.int32)
        new[3:h - 1, 1:w - 2] = s[4:h, 1:w - 2] + s[2:h - 2, 0:w - 3] + s[2:h - 2, 2:w - 1] + s[1:h - 3, 1:w - 2]
        rows, cols, fall = fire.source.stamp(k)
        add = s[rows, cols] + (255 * p.heat * fall.astype(np.float64)).astype(np.int32)
        new[rows, cols] += np.where((fall > 0) & area[rows, cols], add, 0)
        t = np.minimum(new * life // 1024, 255).astype(np.uint8)
    return t.astype(np.float64) / 255.0


@pytest.mark.parametrize("noise", [0.0, 0.8])
def test_float_lattice_has_no_integer_artifacts_near_the_source(noise):
    """Paper Sec. 5.6 / Figure 9: 8-bit integer heat leaves quantisation artifacts near the source, float does
    not. Measured near the source (from 8 rows below it to 24 above), on unsaturated cells: the 8-bit run
    shows flat steps (10 % of vertical neighbours equal: a staircase) and ~200 distinct levels, and loses
    ~27 % of the heat to truncation; the float32 run has no two equal neighbours and follows the exact rule."""
    p = FlameParams(**{**SMALL, "margin": 0, "falloff_noise": noise})
    n = 400
    fire = ClassicFire(p, edges="listing")
    fire.advance(n)
    f32 = np.maximum(fire.lattice.astype(np.float64) - fire.FLOOR, 0.0)
    exact = float64_rule(p, ClassicFire(p, edges="listing"), n)
    u8 = uint8_rule(p, ClassicFire(p, edges="listing"), n)
    sy = int(p.source_y * p.height)
    near = (slice(max(sy - 8, 0), sy + 24), slice(12, 52))

    def staircase(a):
        a = a[near]
        m = (a > 0.02) & (a < 0.98)
        pairs = m[1:] & m[:-1]
        return float((np.diff(a, axis=0) == 0)[pairs].mean()), len(np.unique(a[m])), int(m.sum())

    assert np.abs(f32 - exact).max() < TOL_FLOAT
    flat32, levels32, n32 = staircase(f32)
    flat8, levels8, n8 = staircase(u8)
    assert flat32 == 0.0 and levels32 == n32
    assert flat8 > 0.05 and levels8 < 0.5 * n8
    assert np.abs(u8 - exact)[near].max() > 10 / 255
    assert u8.sum() < 0.9 * exact.sum()


# ---------------------------------------------------------------------------------------------- edges
def lattice_heat(p, edges="zero-flux", steps=400):
    fire = ClassicFire(p, edges=edges)
    fire.advance(steps)
    return np.maximum(fire.lattice - fire.FLOOR, 0.0)


@pytest.mark.parametrize("x_px", [0.0, 3.0, 10.0])
def test_no_heat_sink_at_the_sides(x_px):
    """A flame at or near the image's side keeps all its heat: the lattice extends ``margin`` beyond the image
    with zero-flux sides, so the flame is the centred one moved (the part past the edge is simply not in the
    picture). Listing 1's border, by contrast, drains it (Figure 10, right)."""
    centre = lattice_heat(FlameParams(**SMALL, source_x=0.5))
    edge = lattice_heat(FlameParams(**SMALL, source_x=x_px / SMALL["width"]))
    assert edge.sum() == pytest.approx(centre.sum(), rel=TOL_SHIFT)
    np.testing.assert_allclose(edge.sum(axis=1), centre.sum(axis=1), atol=TOL_SHIFT * centre.sum(axis=1).max())


def test_no_heat_sink_at_a_zero_flux_wall():
    """Without a margin the image edge is a zero-flux wall: a flame whose heat spreads into it (source 10 px
    from it) holds exactly as much heat as a centred one."""
    centre = lattice_heat(FlameParams(**SMALL, source_x=0.5, margin=0))
    wall = lattice_heat(FlameParams(**SMALL, source_x=10 / 64, margin=0))
    assert wall[:, 0].max() > 0.01  # the flame does reach the wall
    assert wall.sum() == pytest.approx(centre.sum(), rel=TOL_SHIFT)


def test_listing1_border_is_a_heat_sink():
    """Control: the same flame 10 px from the side loses heat under Listing 1's border (measured 9 %)."""
    centre = lattice_heat(FlameParams(**SMALL, source_x=0.5, margin=0), "listing")
    edge = lattice_heat(FlameParams(**SMALL, source_x=10 / 64, margin=0), "listing")
    assert edge.sum() < 0.95 * centre.sum()


def test_open_top_lets_heat_leave():
    """A tall flame reaches the top: the outflow row neither piles heat up nor sucks it out (the top rows
    follow the rows below smoothly, instead of going to 0 as under Listing 1)."""
    p = FlameParams(width=32, height=48, radius=5.0, turbulence=1.0, heat=2.0, life=0.999, margin=0, **LISTING)
    t = lattice_heat(p, steps=600)
    top = t[-6:].sum(axis=1)
    assert top.min() > 0.5 and np.all(np.abs(np.diff(top)) < 0.1 * top.max())
    assert float(t.max()) <= 1.0


# ---------------------------------------------------------------------------------------------- sequences
def test_warmup_shows_a_developed_flame_on_the_first_frame():
    p = FlameParams(**SMALL)
    seq = FlameSequence(p)
    first, later = seq.heat(p.start_frame), seq.heat(p.start_frame + 40)
    assert seq.raw_steps(0) == p.warmup_steps == int(np.ceil(2.0 * 96 / 0.75))
    assert first.sum() == pytest.approx(later.sum(), rel=0.05)  # steady power from the first frame on
    cold = FlameSequence(FlameParams(**SMALL, warmup=0.0)).heat(1)
    assert cold.sum() < 0.2 * first.sum()


def test_frames_depend_only_on_seed_and_frame_number():
    p = FlameParams(**SMALL, seed=7)
    a = FlameSequence(p)
    forward = [a.heat(f) for f in (1, 2, 3, 6)]
    b = FlameSequence(p)
    backward = [b.heat(f) for f in (6, 3, 2, 1)][::-1]  # out of order: restarts from step 0
    for x, y in zip(forward, backward):
        assert x.tobytes() == y.tobytes()
    other = FlameSequence(FlameParams(**SMALL, seed=8)).heat(6)
    assert not np.array_equal(other, forward[-1])


def test_frames_before_the_start_are_refused():
    with pytest.raises(ParameterError, match="before the flame's start frame 5"):
        FlameSequence(FlameParams(**SMALL, start_frame=5)).heat(4)


@pytest.mark.parametrize("model, kw", [
    ("classic", dict(width=48, height=96, radius=6.0, turbulence=4.0)),
    ("lbm", dict(width=32, height=64, radius=4.0, turbulence=3.0, lbm_steps_per_frame=16, warmup=1.0)),
])
def test_loop_seam_is_like_any_other_frame_step(model, kw):
    """The last -> first difference of a 24-frame loop (12 cross-faded) is within 1.5x the median frame-to-frame
    difference (measured 0.85x classic, 1.2x lbm), where cutting the raw sequence would jump 3x (classic) and
    10x (lbm). The blend spreads 1/(blend + 1) of that jump over each blended frame, so a flame that changes
    faster needs a longer blend (lbm with 8: 1.54x)."""
    loop, blend = 24, 12
    p = FlameParams(model=model, loop=True, loop_frames=loop, loop_blend=blend, **kw)
    seq = FlameSequence(p)
    frames = [seq.heat(p.start_frame + i) for i in range(loop)]
    steps = [np.abs(frames[i + 1] - frames[i]).mean() for i in range(loop - 1)]
    seam = np.abs(frames[0] - frames[-1]).mean()
    assert seam <= SEAM_FACTOR * np.median(steps)
    assert seq.heat(p.start_frame + loop).tobytes() == frames[0].tobytes()  # frame numbers wrap
    assert seq.heat(p.start_frame - 1).tobytes() == frames[-1].tobytes()
    raw = FlameSequence(FlameParams(model=model, **kw))
    cut = np.abs(raw.heat(p.start_frame) - raw.heat(p.start_frame + loop - 1)).mean()
    assert cut > 2 * np.median(steps)  # control: the seam test can fail


def test_loop_without_the_frame_cache_gives_the_same_frames(monkeypatch):
    kw = dict(**SMALL, loop=True, loop_frames=12, loop_blend=4)
    cached = [FlameSequence(FlameParams(**kw)).heat(f) for f in range(1, 13)]
    monkeypatch.setattr(flame, "LOOP_CACHE_BYTES", 0)  # checkpoint after the blend, re-simulate the rest
    seq = FlameSequence(FlameParams(**kw))
    again = [seq.heat(f) for f in range(1, 13)]
    assert all(a.tobytes() == b.tobytes() for a, b in zip(cached, again))
    assert seq._checkpoint is not None and len(seq._cache) == 8


def test_lbm_flame_rises_and_stays_finite():
    p = FlameParams(model="lbm", width=32, height=64, radius=4.0, lbm_steps_per_frame=16, warmup=1.0)
    seq = FlameSequence(p)
    img = seq.heat(3)
    assert img.dtype == np.float32 and np.isfinite(img).all() and 0.0 <= img.min() and img.max() <= 1.0
    src_row = 63 - int(p.source_y * 64)
    assert img[:src_row - 8].sum() > 3 * img[src_row + 4:].sum()


# ---------------------------------------------------------------------------------------------- randomness
def test_hash_is_stable_across_platforms():
    """Tabulated outputs: splitmix64 in integer arithmetic, so any change of these bytes is a bug."""
    assert flame._splitmix64(0) == 0xE220A8397B1DCDAF  # the reference implementation's first output
    assert hash_uniform(0, 1, np.arange(3), 0).tolist() == [0.8193382636014529, 0.42260663298271006,
                                                            0.5131472442269205]
    assert hash_uniform(12345, 2, 7, np.arange(3)).tolist() == [0.8237269762073877, 0.023633976592646655,
                                                                0.23620244118375566]


def test_jitter_stays_in_the_turbulence_disc():
    j = flame._disc_jitter(3, np.arange(5000, dtype=np.int64))
    r = np.hypot(j[:, 0], j[:, 1])
    assert r.max() < 1.0 and abs(float(np.mean(r ** 2)) - 0.5) < 0.02  # uniform in the disc: E[r^2] = 1/2


# ---------------------------------------------------------------------------------------------- colour
def test_colour_is_the_blackbody_table_times_the_intensity_curve():
    p = FlameParams(**SMALL, t_min=900.0, t_max=2400.0, intensity=3.0, gamma=2.0, alpha_gain=4.0)
    heat = np.linspace(0, 1, 11, dtype=np.float32)[None]
    rgba, emission = flame_rgba(heat, p)
    table = BlackbodyTable(900.0, 2400.0)
    np.testing.assert_allclose(emission, table(heat) * (3.0 * heat ** 2)[..., None], rtol=1e-6)
    np.testing.assert_array_equal(rgba[..., :3], emission)  # EXR: premultiplied, linear
    np.testing.assert_allclose(rgba[..., 3], np.clip(4.0 * heat, 0, 1))
    png, _ = flame_rgba(heat, p, table, "png16")
    a = rgba[..., 3:]
    straight = np.where(a > 0, emission / np.where(a > 0, a, 1), emission)
    np.testing.assert_allclose(png[..., :3], srgb_encode(straight), atol=1e-6)


def test_srgb_encode_reference_values():
    np.testing.assert_allclose(srgb_encode([0.0, 0.0031308, 0.18, 1.0, 2.0]),
                               [0.0, 0.04044994, 0.46135613, 1.0, 1.0], atol=1e-6)


def test_non_finite_heat_is_refused():
    with pytest.raises(ParameterError, match="finite"):
        flame_rgba(np.array([[0.5, np.nan]], np.float32), FlameParams(**SMALL))


# ---------------------------------------------------------------------------------------------- bakes
def test_exr_bake_manifest_and_pixels(tmp_path):
    p = FlameParams(**SMALL)
    man = bake_flame(p, tmp_path / "b", 1, 2)
    assert man["kind"] == "flame" and man["model"] == "classic"
    assert man["pixels"]["alpha"] == "premultiplied" and man["pixels"]["colorspace"] == "Linear Rec.709"
    assert man["sequence"] == {"start_frame": 1, "warmup_steps": p.warmup_steps, "steps_per_frame": 2,
                               "loop": {"enabled": False}}
    seq = FlameSequence(p)
    for entry in man["files"]:
        heat = seq.heat(entry["frame"])
        assert entry["flame_power"] == pytest.approx(float(heat.sum(dtype=np.float64)), abs=1e-6)
        px = read_image(tmp_path / "b" / entry["file"])
        assert px.shape == (96, 64, 4)
        rgba, _ = flame_rgba(heat, p)
        np.testing.assert_allclose(px, rgba, rtol=TOL_HALF, atol=2.0 ** -24)
        # rows near the bottom hold the source, the flame extends up from it
        assert px[-30:, :, 3].sum() > px[:30, :, 3].sum() > 0
    on_disk = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert on_disk["files"] == man["files"]


@pytest.mark.parametrize("fmt, bits", [("png8", 8), ("png16", 16)])
def test_png_bake_is_srgb_with_straight_alpha(tmp_path, fmt, bits):
    p = FlameParams(**SMALL, alpha_gain=1.5)
    man = bake_flame(p, tmp_path / "b", 1, 1, file_format=fmt)
    assert man["pixels"]["alpha"] == "straight" and man["pixels"]["colorspace"] == "sRGB"
    assert man["files"][0]["file"] == "flame_0001.png"
    cfg = oiio.ImageSpec()
    cfg.attribute("oiio:UnassociatedAlpha", 1)  # read the file's own (straight) values
    inp = oiio.ImageInput.open(str(tmp_path / "b" / "flame_0001.png"), cfg)
    assert inp.spec().format == (oiio.UINT8 if bits == 8 else oiio.UINT16)
    px = inp.read_image(oiio.FLOAT)
    inp.close()
    rgba, _ = flame_rgba(FlameSequence(p).heat(1), p, file_format=fmt)
    np.testing.assert_allclose(px, rgba, atol=0.5 / (2 ** bits - 1) + 1e-6)
    faint = (px[..., 3] > 0.01) & (px[..., 3] < 0.2)
    assert faint.any() and px[..., 0][faint].max() > 0.5  # straight: faint pixels keep their full colour


def test_chunk_bakes_equal_the_full_bake_byte_for_byte(tmp_path):
    for model, kw in [("classic", SMALL), ("lbm", dict(width=24, height=40, radius=3.0, lbm_steps_per_frame=8,
                                                           warmup=0.5))]:
        p = FlameParams(model=model, **kw)
        full = bake_flame(p, tmp_path / f"{model}-full", 1, 4)
        part = bake_flame(p, tmp_path / f"{model}-part", 3, 4)
        assert {e["frame"]: e["sha256"] for e in full["files"] if e["frame"] >= 3} == \
               {e["frame"]: e["sha256"] for e in part["files"]}
        for f in (3, 4):
            name = f"flame_{f:04d}.exr"
            assert sha256(tmp_path / f"{model}-full" / name) == sha256(tmp_path / f"{model}-part" / name)


# ---------------------------------------------------------------------------------------------- parameters
@pytest.mark.parametrize("kwargs, match", [
    ({"width": 0}, "width must be >= 8"),
    ({"height": -4}, "height must be >= 8"),
    ({"width": 12.5}, "whole number"),
    ({"life": float("nan")}, "finite"),
    ({"heat": float("inf")}, "finite"),
    ({"radius": -1.0}, "radius must be >= 0.5"),
    ({"model": "fluid"}, "model must be one of classic, lbm"),
    ({"loop_blend": 48}, "loop_blend .* must be smaller than loop_frames"),
    ({"t_min": 3000.0, "t_max": 1000.0}, "swap them"),
    ({"lbm_tau": 0.5}, r"lbm_tau must be >= 0.501"),
    ({"lbm_speed": 0.0}, "lbm_speed must be > 0"),
    ({"lbm_speed": 0.3}, "lbm_speed must be <= 0.2"),
    ({"radius": 500.0}, "larger than the image"),
    ({"loop": 1}, "true or false"),
])
def test_bad_parameters_say_what_to_change(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        FlameParams(**{**SMALL, **kwargs})


def test_memory_is_checked_before_allocating(monkeypatch):
    with pytest.raises(ParameterError, match=r"MiB.*lower the width"):
        FlameSequence(FlameParams(model="lbm", width=4096, height=4096)).heat(1)
    monkeypatch.setattr(flame, "MAX_BYTES", 2 ** 20)
    with pytest.raises(ParameterError, match=r"classic flame .* MiB, above the 1 MiB limit"):
        ClassicFire(FlameParams(width=512, height=512))


def test_params_round_trip_and_document_themselves():
    p = FlameParams(**SMALL, model="lbm", seed=3)
    assert FlameParams.from_dict(p.to_dict()) == p
    with pytest.raises(ParameterError, match="unknown flame parameter"):
        FlameParams.from_dict({"colour": 1})
    for f in dataclasses.fields(FlameParams):
        assert f.metadata["help"] and f.metadata["models"]


# ---------------------------------------------------------------------------------------------- command line
def cli(*args):
    return subprocess.run([sys.executable, "-m", "ldrm_addon", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)


def test_cli_bake_flame(tmp_path):
    out = tmp_path / "cli"
    r = cli("bake-flame", "--out", out, "--frames", "2-3", "--width", 32, "--height", 48, "--radius", 4,
            "--model", "classic", "--seed", 5, "--quiet")
    assert r.returncode == 0, r.stderr
    assert sorted(x.name for x in out.iterdir()) == ["flame_0002.exr", "flame_0003.exr", "manifest.json"]
    man = json.loads((out / "manifest.json").read_text())
    assert man["seed"] == 5 and man["parameters"]["width"] == 32
    direct = bake_flame(FlameParams(width=32, height=48, radius=4.0, seed=5), tmp_path / "api", 2, 3)
    assert [e["sha256"] for e in direct["files"]] == [e["sha256"] for e in man["files"]]


def test_cli_bad_input_exits_2_with_the_reason(tmp_path):
    r = cli("bake-flame", "--out", tmp_path / "x", "--frames", "1-2", "--width", 64, "--height", 64,
            "--model", "lbm", "--lbm-tau", 0.4, "--quiet")
    assert r.returncode == 2 and "lbm_tau must be >= 0.501" in r.stderr
    r = cli("bake-flame", "--out", tmp_path / "x", "--frames", "1-2", "--model", "smoke")
    assert r.returncode == 2 and "invalid choice" in r.stderr
