"""Tests of ldrm_addon.bake and the command line ``python -m ldrm_addon bake-ldrm``: files, manifest, EXR format,
reproducibility, bad input and the guarantee that a failed bake keeps the previous one."""

import dataclasses
import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ldrm_addon
from ldrm_addon.bake import bake_ldrm
from ldrm_addon.cubemap import FACE_NAMES, CubeLayout
from ldrm_addon.errors import BakeIOError, CancelledError
from ldrm_addon.imageio import read_image, sha256_file
from ldrm_addon.ldrm import LdrmGenerator
from ldrm_addon.params import LdrmParams

oiio = pytest.importorskip("OpenImageIO")

ROOT = Path(__file__).resolve().parents[2]
# Half floats keep 11 significant bits: round-to-nearest is within 2**-11 of the value, relative; below the
# smallest normal half (6.1e-5) the spacing is 2**-24, so half of it is the absolute floor.
TOL_HALF_REL = 2.0 ** -11
TOL_HALF_ABS = 2.0 ** -25
# Lossless EXR compressions (OpenEXR: none, rle, zips, zip, piz; pxr24 is lossless for half only, b44/dwa lossy).
LOSSLESS = {"none", "rle", "zips", "zip", "piz"}
FRAMES_1_3 = ["ldrm_0001.exr", "ldrm_0002.exr", "ldrm_0003.exr"]


def cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "ldrm_addon", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def hashes(folder):
    return {p.name: sha256(p) for p in sorted(Path(folder).iterdir())}


def leftovers(parent):
    """Hidden staging / swap folders or temporary files a bake might leave behind."""
    return sorted(p.name for p in Path(parent).rglob("*") if p.name.startswith("."))


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """Two CLI bakes of frames 1-3 and one of frames 2-3, each into its own folder."""
    root = tmp_path_factory.mktemp("cli")
    out = {}
    for name, frames in (("a", "1-3"), ("b", "1-3"), ("c", "2-3")):
        r = cli("bake-ldrm", "--out", root / name, "--frames", frames, "--size", 32)
        assert r.returncode == 0, r.stderr
        out[name] = root / name
    out["root"] = root
    return out


# --- files and reproducibility ----------------------------------------------------------------------------

def test_cli_bake_writes_exactly_the_frames_and_manifest(baked):
    assert sorted(os.listdir(baked["a"])) == FRAMES_1_3 + ["manifest.json"]
    assert sorted(os.listdir(baked["c"])) == FRAMES_1_3[1:] + ["manifest.json"]
    assert leftovers(baked["root"]) == []


def test_cli_bake_is_byte_identical_across_runs(baked):
    ha, hb = hashes(baked["a"]), hashes(baked["b"])
    assert len(ha) == 4 and ha == hb


def test_partial_range_gives_the_same_frames(baked):
    for name in FRAMES_1_3[1:]:
        assert (baked["c"] / name).read_bytes() == (baked["a"] / name).read_bytes()
    assert (baked["a"] / FRAMES_1_3[0]).read_bytes() != (baked["a"] / FRAMES_1_3[1]).read_bytes()


# --- manifest ---------------------------------------------------------------------------------------------

def test_manifest_has_the_specified_keys(baked):
    m = json.loads((baked["a"] / "manifest.json").read_text())
    lay = m["layout"]
    assert (lay["width"], lay["height"]) == (3 * 34, 2 * 34)
    assert set(lay["faces"]) == set(FACE_NAMES) == {"+X", "-X", "+Y", "-Y", "+Z", "-Z"}
    for face in lay["faces"].values():
        assert {"rect", "center", "right", "down"} <= set(face)
        assert len(face["rect"]) == 4 and all(len(face[k]) == 3 for k in ("center", "right", "down"))
    assert CubeLayout.from_manifest(lay) == CubeLayout(32, 1)
    assert (m["frames"]["first"], m["frames"]["last"], m["frames"]["count"]) == (1, 3, 3)
    assert m["fps"] == 24.0
    assert m["file_pattern"] == "ldrm_{frame:04d}.exr"
    assert [m["file_pattern"].format(frame=f) for f in (1, 2, 3)] == FRAMES_1_3
    expected = LdrmParams(size=32)
    assert set(m["parameters"]) == {f.name for f in dataclasses.fields(LdrmParams)}
    assert LdrmParams.from_dict(m["parameters"]) == expected
    assert m["seed"] == expected.seed
    assert m["bake_format"] == ldrm_addon.BAKE_FORMAT
    assert [e["frame"] for e in m["files"]] == [1, 2, 3]
    assert [e["file"] for e in m["files"]] == FRAMES_1_3


def test_manifest_hashes_match_files(baked):
    for folder in (baked["a"], baked["c"]):
        m = json.loads((folder / "manifest.json").read_text())
        assert len(m["files"]) == len(os.listdir(folder)) - 1
        for entry in m["files"]:
            assert entry["sha256"] == sha256(folder / entry["file"])


def test_manifest_records_non_default_parameters(tmp_path):
    r = cli("bake-ldrm", "--out", tmp_path / "o", "--frames", "4", "--size", 8, "--seed", 77, "--t-min", 1500,
            "--energy-preserving", "false", "--fps", 30, "--quiet")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "o" / "manifest.json").read_text())
    p = LdrmParams.from_dict(m["parameters"])
    assert p == LdrmParams(size=8, seed=77, t_min=1500.0, energy_preserving=False, fps=30.0)
    assert m["seed"] == 77 and m["fps"] == 30.0
    assert (m["frames"]["first"], m["frames"]["last"]) == (4, 4)
    assert sorted(os.listdir(tmp_path / "o")) == ["ldrm_0004.exr", "manifest.json"]


# --- EXR format and pixels --------------------------------------------------------------------------------

def test_exr_is_lossless_half_rgb_and_matches_frames(baked):
    gen = LdrmGenerator(LdrmParams(size=32))
    for frame, name in enumerate(FRAMES_1_3, start=1):
        inp = oiio.ImageInput.open(str(baked["a"] / name))
        assert inp is not None, oiio.geterror()
        try:
            spec = inp.spec()
            assert inp.format_name() == "openexr"
            assert spec.format == oiio.TypeDesc(oiio.HALF)
            assert spec.nchannels == 3 and tuple(spec.channelnames) == ("R", "G", "B")
            assert (spec.width, spec.height) == (102, 68)
            assert spec.get_string_attribute("compression").lower() in LOSSLESS
            pixels = inp.read_image(oiio.FLOAT)
        finally:
            inp.close()
        ref = gen.frame(frame)
        assert pixels.shape == ref.shape
        err = np.abs(pixels - ref)
        assert np.all(err <= TOL_HALF_REL * np.abs(ref) + TOL_HALF_ABS)
        assert np.max(err) > 0  # really read through half precision, not a float copy


# --- help and bad input -----------------------------------------------------------------------------------

def test_help_mentions_every_parameter():
    r = cli("bake-ldrm", "--help")
    assert r.returncode == 0
    squeezed = "".join(r.stdout.split())  # argparse re-wraps the text (also at hyphens)
    for f in dataclasses.fields(LdrmParams):
        assert f"--{f.name.replace('_', '-')}" in r.stdout
        assert "".join(f.metadata["help"].split()) in squeezed  # the tooltip text, in full
    for opt in ("--out", "--frames"):
        assert opt in r.stdout


BAD_CLI = [
    (["--size", "0"], "size"),
    (["--frames", "5-1"], "frame range"),
    (["--frequency", "nan"], "frequency"),
    (["--frames", "one-three"], "frames"),
    (["--t-min", "3000", "--t-max", "2000"], "t_min"),
    (["--octaves", "17"], "octaves"),
    (["--fps", "0"], "fps"),
]


def _assert_one_line_error(r, name):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith("error: ") and name in lines[0]


@pytest.mark.parametrize("args,name", BAD_CLI, ids=[" ".join(a) for a, _ in BAD_CLI])
def test_bad_input_exits_2_with_one_line(tmp_path, args, name):
    base = {"--out": str(tmp_path / "out"), "--frames": "1-3", "--size": "8"}
    for k, v in zip(args[::2], args[1::2]):
        base[k] = v
    r = cli("bake-ldrm", *[x for kv in base.items() for x in kv])
    _assert_one_line_error(r, name)
    assert not (tmp_path / "out").exists()
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("args,name", [(["--size", "abc"], "size"), (["--energy-preserving", "maybe"],
                                                                       "energy-preserving")])
def test_unparsable_values_exit_2_with_one_line(tmp_path, args, name):
    """Values argparse itself rejects are bad input too: same exit status and one-line message."""
    r = cli("bake-ldrm", "--out", tmp_path / "out", "--frames", "1-3", *args)
    _assert_one_line_error(r, name)


# --- failed bakes keep the previous bake ------------------------------------------------------------------

def _good_bake(folder):
    bake_ldrm(LdrmParams(size=8), folder, 1, 3)
    before = hashes(folder)
    assert sorted(before) == FRAMES_1_3 + ["manifest.json"]
    return before


def test_cancelled_bake_keeps_previous_bake(tmp_path):
    out = tmp_path / "bake"
    before = _good_bake(out)
    calls = []

    def should_cancel():
        calls.append(1)
        return len(calls) > 2  # two new frames are written to staging first

    with pytest.raises(CancelledError):
        bake_ldrm(LdrmParams(size=8, seed=1), out, 1, 5, should_cancel=should_cancel)
    assert len(calls) == 3
    assert hashes(out) == before
    _assert_only_valid_partial(tmp_path, {1, 2})


def test_failing_bake_keeps_previous_bake(tmp_path):
    out = tmp_path / "bake"
    before = _good_bake(out)

    def progress(done, total, frame):
        assert total == 4
        if done == 2:
            raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        bake_ldrm(LdrmParams(size=8, seed=1), out, 1, 4, progress=progress)
    assert hashes(out) == before
    _assert_only_valid_partial(tmp_path, {1, 2})


def _assert_only_valid_partial(tmp_path, frames):
    """A stopped bake leaves no swap folder, and its staging folder holds exactly the frames it finished,
    each complete (it reads back) and journalled with its hash, for the next run to resume from."""
    assert sorted(os.listdir(tmp_path)) == [".bake.partial", "bake"]
    staging = tmp_path / ".bake.partial"
    frames_on_disk = {int(p.stem.split("_")[1]) for p in staging.glob("ldrm_*.exr")}
    assert frames_on_disk == frames
    for p in staging.glob("ldrm_*.exr"):
        assert read_image(p).shape == (20, 30, 3)
    journal = [json.loads(line) for j in staging.glob("journal-*.jsonl") for line in j.read_text().splitlines()]
    assert {e["frame"] for e in journal} == frames
    assert all(e["sha256"] == sha256_file(staging / e["file"]) for e in journal)


def test_successful_rebake_replaces_previous_bake(tmp_path):
    """Control for the two tests above: the same second bake, not interrupted, does change the files."""
    out = tmp_path / "bake"
    before = _good_bake(out)
    seen = []
    manifest = bake_ldrm(LdrmParams(size=8, seed=1), out, 1, 4, progress=lambda *a: seen.append(a))
    assert seen == [(1, 4, 1), (2, 4, 2), (3, 4, 3), (4, 4, 4)]
    after = hashes(out)
    assert sorted(after) == ["ldrm_0001.exr", "ldrm_0002.exr", "ldrm_0003.exr", "ldrm_0004.exr", "manifest.json"]
    assert all(after[k] != before[k] for k in before)
    assert manifest["seed"] == 1
    assert sorted(os.listdir(tmp_path)) == ["bake"]


def test_output_folder_that_is_a_file_raises(tmp_path):
    target = tmp_path / "not_a_folder"
    target.write_bytes(b"precious")
    with pytest.raises(BakeIOError, match="is a file"):
        bake_ldrm(LdrmParams(size=4), target, 1, 1)
    assert target.read_bytes() == b"precious"
    assert sorted(os.listdir(tmp_path)) == ["not_a_folder"]
    r = cli("bake-ldrm", "--out", target, "--frames", "1", "--size", 4)
    assert r.returncode == 1
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and r.stderr.startswith("error: ")
    assert "is a file" in r.stderr


def test_output_folder_with_foreign_files_raises(tmp_path):
    out = tmp_path / "renders"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    (out / "beauty.png").write_bytes(b"\x89PNG")
    with pytest.raises(BakeIOError, match="notes.txt"):
        bake_ldrm(LdrmParams(size=4), out, 1, 1)
    assert sorted(os.listdir(out)) == ["beauty.png", "notes.txt"]
    assert (out / "notes.txt").read_text() == "keep me"
    assert sorted(os.listdir(tmp_path)) == ["renders"]
    r = cli("bake-ldrm", "--out", out, "--frames", "1", "--size", 4)
    assert r.returncode == 1 and r.stderr.startswith("error: ") and "notes.txt" in r.stderr


def test_stale_staging_from_a_killed_bake_is_not_swapped_in(tmp_path):
    stale = tmp_path / ".bake.partial"
    stale.mkdir()
    (stale / "ldrm_0009.exr").write_bytes(b"half a frame")
    bake_ldrm(LdrmParams(size=4), tmp_path / "bake", 1, 2)
    assert sorted(os.listdir(tmp_path / "bake")) == ["ldrm_0001.exr", "ldrm_0002.exr", "manifest.json"]
    assert sorted(os.listdir(tmp_path)) == ["bake"]
