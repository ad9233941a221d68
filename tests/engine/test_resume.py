"""Resume, reuse, render-farm chunks and parallel baking: a bake that stops part-way and runs again
finishes without recomputing valid frames, never leaves a truncated frame, and gives the same bytes as one
uninterrupted bake."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from ldrm_addon.bake import bake_ldrm, ldrm_frame_bake
from ldrm_addon.imageio import read_image, sha256_file
from ldrm_addon.params import LdrmParams

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PARAMS = LdrmParams(size=8, seed=4)


def hashes(folder):
    return {p: sha256_file(os.path.join(folder, p)) for p in sorted(os.listdir(folder))}


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "bake"
    bake_ldrm(PARAMS, out, 1, 12)
    return hashes(out)


class Boom(Exception):
    pass


def counting(fb, fail_after=None):
    """Wrap ``fb.compute`` to count calls and optionally die after ``fail_after`` frames."""
    calls = []
    real = fb.compute

    def compute(frame):
        if fail_after is not None and len(calls) >= fail_after:
            raise Boom(f"killed before frame {frame}")
        calls.append(frame)
        return real(frame)

    fb.compute = compute
    return calls


def test_interrupted_bake_resumes_without_recomputing(tmp_path, reference):
    out = tmp_path / "bake"
    fb = ldrm_frame_bake(PARAMS, out, 1, 12)
    calls = counting(fb, fail_after=5)
    with pytest.raises(Boom):
        fb.run()
    assert calls == [1, 2, 3, 4, 5] and not out.exists()
    fb2 = ldrm_frame_bake(PARAMS, out, 1, 12)
    assert fb2.total == 7, "the five frames already written should be kept"
    calls2 = counting(fb2)
    fb2.run()
    assert calls2 == list(range(6, 13))
    assert hashes(out) == reference


def test_corrupt_staged_frame_is_baked_again(tmp_path, reference):
    out = tmp_path / "bake"
    fb = ldrm_frame_bake(PARAMS, out, 1, 12)
    counting(fb, fail_after=4)
    with pytest.raises(Boom):
        fb.run()
    staged = tmp_path / ".bake.partial" / "ldrm_0002.exr"
    staged.write_bytes(staged.read_bytes()[:100])  # truncated by something else
    (tmp_path / ".bake.partial" / ".ldrm_0005.abc.tmp.exr").write_bytes(b"half")  # a killed writer's temp
    fb2 = ldrm_frame_bake(PARAMS, out, 1, 12)
    calls = counting(fb2)
    fb2.run()
    assert calls == [2] + list(range(5, 13))
    assert hashes(out) == reference


def test_changed_parameters_do_not_resume(tmp_path):
    out = tmp_path / "bake"
    fb = ldrm_frame_bake(PARAMS, out, 1, 12)
    counting(fb, fail_after=4)
    with pytest.raises(Boom):
        fb.run()
    fb2 = ldrm_frame_bake(LdrmParams(size=8, seed=5), out, 1, 12)
    assert fb2.total == 12


def test_extending_a_bake_reuses_its_valid_frames(tmp_path, reference):
    out = tmp_path / "bake"
    bake_ldrm(PARAMS, out, 1, 6)
    (out / "ldrm_0003.exr").write_bytes(b"corrupt")
    fb = ldrm_frame_bake(PARAMS, out, 1, 12)
    assert fb.reused == 5
    calls = counting(fb)
    fb.run()
    assert calls == [3] + list(range(7, 13))
    assert hashes(out) == reference


def test_farm_chunks_then_finish_equal_a_full_bake(tmp_path, reference):
    out = tmp_path / "bake"
    for chunk in ((7, 12), (1, 3), (4, 6)):  # in any order, as farm tasks finish
        assert bake_ldrm(PARAMS, out, 1, 12, only=chunk) is None or chunk == (4, 6)
    if not (out / "manifest.json").exists():
        fb = ldrm_frame_bake(PARAMS, out, 1, 12)
        calls = counting(fb)
        fb.run()
        assert calls == []
    assert hashes(out) == reference


def test_parallel_bake_gives_the_same_bytes(tmp_path, reference):
    out = tmp_path / "bake"
    bake_ldrm(PARAMS, out, 1, 12, jobs=2)
    assert hashes(out) == reference


def test_parallel_bake_applies_the_write_options_like_a_serial_one(tmp_path, reference):
    """Serial and parallel frames go through one write function (bake.write_frame) with the same options: a
    worker's files carry the options asked for, not the defaults."""
    options = {"compression": "piz", "colorspace": "Linear Rec.709", "straight_alpha": True}
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    bake_ldrm(PARAMS, serial, 1, 6, write_options=options)
    bake_ldrm(PARAMS, parallel, 1, 6, jobs=2, write_options=options)
    assert hashes(serial) == hashes(parallel)
    frames = [f"ldrm_{f:04d}.exr" for f in range(1, 7)]
    assert all(hashes(serial)[f] != reference[f] for f in frames)  # piz and the colour space really applied


def test_write_frame_keeps_straight_alpha_and_is_what_flame_bakes_use(tmp_path, monkeypatch):
    import numpy as np

    from ldrm_addon import bake
    from ldrm_addon.flame import FlameParams, bake_flame

    rgba = np.zeros((4, 4, 4), np.float32)
    rgba[..., 0], rgba[..., 3] = 0.6, 0.5  # straight: red stays 0.6 where alpha is 0.5
    entry = bake.write_frame(tmp_path / "a", "flame_{frame:04d}.png", 3, rgba, {"x": 1}, "uint8",
                             {"straight_alpha": True, "colorspace": "sRGB"})
    assert entry["frame"] == 3 and entry["file"] == "flame_0003.png" and entry["x"] == 1
    assert entry["sha256"] == sha256_file(tmp_path / "a" / "flame_0003.png")
    back = read_image(tmp_path / "a" / "flame_0003.png")  # OpenImageIO premultiplies a PNG when reading it
    # Stored straight, 0.6, it reads 0.6 * 0.5; taken as premultiplied it would be stored 0.6 / 0.5 -> 1 and read 0.5.
    assert abs(float(back[0, 0, 0]) - 0.3) < 1 / 255 and abs(float(back[0, 0, 3]) - 0.5) < 1 / 255
    calls = []
    real = bake.write_frame
    monkeypatch.setattr(bake, "write_frame", lambda *a, **k: calls.append(a[6]) or real(*a, **k))
    bake_flame(FlameParams(width=16, height=24), tmp_path / "flame", 1, 3, file_format="png8")
    assert calls == [{"straight_alpha": True, "colorspace": "sRGB"}] * 3


def test_killed_process_leaves_no_truncated_frame_and_resumes(tmp_path):
    """SIGKILL a real bake part-way: every frame file in staging reads back whole, and the next run finishes
    with the same bytes as an uninterrupted bake."""
    out, ref = tmp_path / "bake", tmp_path / "ref"
    # 120 frames: the kill lands after 20 (polled every 20 ms; a frame takes about 10 ms here), far from the end
    args = [sys.executable, "-m", "ldrm_addon", "bake-ldrm", "--frames", "1-120", "--size", "48", "--quiet"]
    proc = subprocess.Popen(args + ["--out", str(out)], cwd=ROOT)
    staging = tmp_path / ".bake.partial"
    deadline = time.time() + 60
    while time.time() < deadline and len(list(staging.glob("ldrm_*.exr"))) < 20:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = sorted(staging.glob("ldrm_*.exr"))
    assert 20 <= len(done) < 120, "the kill was meant to land part-way"
    for p in done:
        assert read_image(p).shape == (2 * 50, 3 * 50, 3)
    journal = [json.loads(line) for j in staging.glob("journal-*.jsonl")
               for line in j.read_text().splitlines() if line.strip()]
    assert len(journal) >= len(done) - 1  # at most the frame being journalled when killed
    r = subprocess.run(args + ["--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    subprocess.run(args + ["--out", str(ref)], cwd=ROOT, check=True)
    assert hashes(out) == hashes(ref)
    assert sorted(os.listdir(tmp_path)) == ["bake", "ref"]
