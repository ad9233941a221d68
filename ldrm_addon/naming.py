"""Bake folders and frame file names: the one authority (pure Python; no bpy, no file writes).

Frame files are numbered the way Blender plays image sequences: the last run of digits before the extension
is the frame number, zero-padded to its width. Every piece of ldrm that builds, parses or recognises a frame's
file name, a bake's staging folder or a light's default bake folder calls this module.

>>> frame_file(LDRM_PATTERN, 7)
'ldrm_0007.exr'
>>> split_numbered("torch_v2_0012.exr")
('torch_v2_', '0012', '.exr')
>>> sequence_file("/bakes/ldrm_0001.exr", 12)
'/bakes/ldrm_0012.exr'
>>> light_folder_name('Torch: "left"')
'Torch_ _left_'
>>> default_light_folder("Torch", "_flame")
'//ldrm/Torch_flame/'
"""

from __future__ import annotations

import os
import re

from .errors import ParameterError

MANIFEST = "manifest.json"
LDRM_PATTERN = "ldrm_{frame:04d}.exr"
FLAME_PATTERN_EXR = "flame_{frame:04d}.exr"
FLAME_PATTERN_PNG = "flame_{frame:04d}.png"

# head, digits, extension: "ldrm_0003.exr" -> ("ldrm_", "0003", ".exr"). Digits must end right before the
# extension, as in every pattern above and in Blender's numbered sequences.
_NUMBERED = re.compile(r"^(.*?)(\d+)(\.[A-Za-z0-9]+)$")
# The files a bake folder holds (and a bake may replace): its manifest and its numbered EXR/PNG frames.
_BAKE_FILE = re.compile(r"^(manifest\.json|[a-z]+_-?\d+\.(exr|png))$")
# Characters no common file system accepts in a folder name.
_UNSAFE = re.compile(r'[\x00-\x1f<>:"/\\|?*]')


def frame_file(pattern: str, frame: int) -> str:
    """The file name of ``frame`` in a bake written with ``pattern`` (e.g. :data:`LDRM_PATTERN`)."""
    if frame < 0:
        raise ParameterError(f"frame {frame} is negative; Blender image sequences need frame numbers >= 0, "
                             f"so move the scene's frame range to start at 0 or later")
    return pattern.format(frame=frame)


def split_numbered(name: str) -> tuple[str, str, str] | None:
    """``(head, digits, extension)`` of a numbered file name, or None if it has no frame number."""
    m = _NUMBERED.match(name)
    return (m.group(1), m.group(2), m.group(3)) if m else None


def sequence_file(path: str, number: int) -> str:
    """The file of frame ``number`` of the sequence that ``path`` belongs to (same folder, head, width and
    extension)."""
    folder, name = os.path.split(path)
    parts = split_numbered(name)
    if parts is None:
        raise ParameterError(f"{name} has no frame number in its name, so it cannot be played as a sequence")
    head, digits, ext = parts
    return os.path.join(folder, f"{head}{number:0{len(digits)}d}{ext}")


def sequence_range(path: str, names) -> tuple[int, int] | None:
    """``(first, last)`` file numbers of the contiguous run of ``names`` (a folder's listing) that contains
    ``path``'s file, or None if it has no frame number."""
    parts = split_numbered(os.path.basename(path))
    if parts is None:
        return None
    head, digits, ext = parts
    numbers = set()
    for other in names:
        p = split_numbered(other)
        if p is not None and p[0] == head and p[2] == ext:
            numbers.add(int(p[1]))
    lo = hi = int(digits)
    while lo - 1 in numbers:
        lo -= 1
    while hi + 1 in numbers:
        hi += 1
    return lo, hi


def is_bake_file(name: str) -> bool:
    """True for the files a bake writes into its folder (a manifest, numbered EXR or PNG frames)."""
    return _BAKE_FILE.match(name) is not None


def staging_folder(out_dir: os.PathLike | str) -> str:
    """The hidden folder beside ``out_dir`` where a bake writes its frames before they replace the old ones."""
    out_dir = os.path.normpath(os.fspath(out_dir))
    parent, name = os.path.split(out_dir)
    return os.path.join(parent, f".{name}.partial")


def light_folder_name(name: str) -> str:
    """A folder name for a light: its name with only the characters no file system accepts replaced, so
    'Torch 1', 'Fackel' and non-ASCII names keep their spelling."""
    clean = _UNSAFE.sub("_", name).strip(" .")
    return clean or "light"


def default_light_folder(light_name: str, suffix: str = "") -> str:
    """The default, blend-relative bake folder of a light: ``//ldrm/<light name><suffix>/``."""
    return f"//ldrm/{light_folder_name(light_name)}{suffix}/"
