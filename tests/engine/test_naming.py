"""Bake folders and frame file names (ldrm_addon/naming.py), the one authority for them."""

import os

import pytest

from ldrm_addon import naming
from ldrm_addon.errors import ParameterError


@pytest.mark.parametrize("pattern, frame, want", [
    (naming.LDRM_PATTERN, 0, "ldrm_0000.exr"), (naming.LDRM_PATTERN, 1, "ldrm_0001.exr"),
    (naming.LDRM_PATTERN, 12345, "ldrm_12345.exr"), (naming.FLAME_PATTERN_PNG, 42, "flame_0042.png"),
])
def test_frame_file(pattern, frame, want):
    assert naming.frame_file(pattern, frame) == want
    head, digits, ext = naming.split_numbered(want)
    assert int(digits) == frame and naming.is_bake_file(want)


def test_negative_frames_are_refused_with_what_to_change():
    with pytest.raises(ParameterError, match="start at 0 or later"):
        naming.frame_file(naming.LDRM_PATTERN, -1)


@pytest.mark.parametrize("name, want", [
    ("ldrm_0003.exr", ("ldrm_", "0003", ".exr")),
    ("torch v2 0012.png", ("torch v2 ", "0012", ".png")),
    ("a12b_007.EXR", ("a12b_", "007", ".EXR")),   # the last digit run before the extension
    ("0001.exr", ("", "0001", ".exr")),
    ("atlas.exr", None), ("ldrm_0003", None), ("ldrm_0003.tar.gz", None),
])
def test_split_numbered(name, want):
    assert naming.split_numbered(name) == want


def test_sequence_file_keeps_folder_head_width_and_extension():
    assert naming.sequence_file(os.path.join("a b", "x_01.png"), 7) == os.path.join("a b", "x_07.png")
    assert naming.sequence_file("ldrm_0001.exr", 123456) == "ldrm_123456.exr"
    with pytest.raises(ParameterError, match="no frame number"):
        naming.sequence_file("atlas.exr", 2)


def test_sequence_range_is_the_contiguous_run_around_the_file():
    names = ["ldrm_0003.exr", "ldrm_0004.exr", "ldrm_0005.exr", "ldrm_0007.exr", "other_0006.exr",
             "ldrm_0006.png", "manifest.json"]
    assert naming.sequence_range("/x/ldrm_0004.exr", names) == (3, 5)
    assert naming.sequence_range("/x/ldrm_0007.exr", names) == (7, 7)
    assert naming.sequence_range("/x/atlas.exr", names) is None


@pytest.mark.parametrize("name, ours", [
    ("manifest.json", True), ("ldrm_0001.exr", True), ("flame_0001.png", True), ("ldrm_-001.exr", True),
    ("notes.txt", False), ("Render_0001.exr", False), ("ldrm_0001.exr.tmp", False), (".journal", False),
])
def test_is_bake_file(name, ours):
    assert naming.is_bake_file(name) is ours


def test_staging_folder_is_hidden_beside_the_bake():
    assert naming.staging_folder(os.path.join("bakes", "Torch")) == os.path.join("bakes", ".Torch.partial")
    assert naming.staging_folder(os.path.join("bakes", "Torch") + os.sep) == os.path.join("bakes", ".Torch.partial")


@pytest.mark.parametrize("name, want", [
    ("Torch", "Torch"), ("Torch 1", "Torch 1"), ("Fackel", "Fackel"), ("火把", "火把"),
    ('a/b\\c:d*e?f"g<h>i|j', "a_b_c_d_e_f_g_h_i_j"), ("  .. ", "light"), ("x\x00y", "x_y"),
])
def test_light_folder_name(name, want):
    assert naming.light_folder_name(name) == want


def test_default_light_folder():
    assert naming.default_light_folder("Torch 1") == "//ldrm/Torch 1/"
    assert naming.default_light_folder("a/b", "_flame") == "//ldrm/a_b_flame/"
