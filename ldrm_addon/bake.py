"""Baking frame sequences to a folder: staging, hashing, the manifest, and the swap that keeps the last good bake.

A bake writes its frames into a hidden staging folder beside the target (``.<name>.partial``), then the manifest,
then swaps the staging folder into place with two renames. Until that swap the previous bake is untouched, so a
cancelled or failed bake never replaces a good one.
"""

from __future__ import annotations

import os
import re
import shutil
import time
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from . import __version__, validate
from .errors import BakeIOError, CancelledError, ParameterError
from .imageio import atomic_target, read_json, sha256_file, write_image, write_json
from .ldrm import LdrmGenerator
from .params import LdrmParams

__all__ = ["MANIFEST", "LDRM_PATTERN", "FrameBake", "bake_ldrm", "frame_file", "load_manifest"]

MANIFEST = "manifest.json"
LDRM_PATTERN = "ldrm_{frame:04d}.exr"
_OURS = re.compile(r"^(manifest\.json|[a-z]+_-?\d+\.(exr|png))$")

Progress = Callable[[int, int, int], None]  # (frames done, frames total, frame just written)


def frame_file(pattern: str, frame: int) -> str:
    if frame < 0:
        raise ParameterError(f"frame {frame} is negative; Blender image sequences need frame numbers >= 0, "
                             f"so move the scene's frame range to start at 0 or later")
    return pattern.format(frame=frame)


class FrameBake:
    """One bake, frame by frame, so a caller (a modal operator, the CLI) can show progress and stop between frames.

    ``compute(frame) -> (pixels, extra)`` gives the pixels of a frame and a dict of per-frame values for the
    manifest. Call :meth:`step` until it returns False, then :meth:`commit`; or :meth:`abort` to drop the staging
    folder and keep the previous bake.
    """

    def __init__(self, out_dir: str | os.PathLike, first: int, last: int, pattern: str,
                 compute: Callable[[int], tuple[np.ndarray, dict]], manifest: dict, bits: str = "half"):
        self.first, self.last = validate.frame_range(first, last)
        frame_file(pattern, self.first)
        self.out_dir = Path(out_dir).absolute()
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise BakeIOError(f"{self.out_dir} is a file, not a folder; choose a folder for the bake")
        self._check_foreign(self.out_dir)
        self.staging = self.out_dir.parent / f".{self.out_dir.name}.partial"
        if self.staging.exists():  # left by a killed bake: start clean, so no stale frame is swapped in
            shutil.rmtree(self.staging)
        atomic_target(self.staging / "x")
        self.pattern, self.compute, self.bits = pattern, compute, bits
        self.manifest = dict(manifest)
        self.files: list[dict] = []
        self.next_frame = self.first
        self.compute_s = 0.0
        self.write_s = 0.0

    @staticmethod
    def _check_foreign(folder: Path) -> None:
        if folder.is_dir():
            foreign = [p.name for p in folder.iterdir() if not _OURS.match(p.name)]
            if foreign:
                raise BakeIOError(f"{folder} holds files that are not part of a bake ({', '.join(sorted(foreign)[:3])}"
                                  f"{'...' if len(foreign) > 3 else ''}); choose an empty or bake-only folder")

    @property
    def total(self) -> int:
        return self.last - self.first + 1

    @property
    def done(self) -> int:
        return self.next_frame - self.first

    def step(self) -> bool:
        """Compute and write the next frame; False once every frame is written."""
        if self.next_frame > self.last:
            return False
        f = self.next_frame
        t0 = time.perf_counter()
        pixels, extra = self.compute(f)
        t1 = time.perf_counter()
        name = frame_file(self.pattern, f)
        write_image(self.staging / name, pixels, bits=self.bits)
        self.write_s += time.perf_counter() - t1
        self.compute_s += t1 - t0
        self.files.append({"frame": f, "file": name, "sha256": sha256_file(self.staging / name), **extra})
        self.next_frame += 1
        return self.next_frame <= self.last

    def run(self, progress: Progress | None = None, should_cancel: Callable[[], bool] | None = None) -> dict:
        """Bake every frame, then commit; cancelled or failed bakes leave the previous bake in place."""
        try:
            while self.next_frame <= self.last:
                if should_cancel is not None and should_cancel():
                    raise CancelledError("bake cancelled; the previous bake is unchanged")
                self.step()
                if progress is not None:
                    progress(self.done, self.total, self.next_frame - 1)
        except BaseException:
            self.abort()
            raise
        return self.commit()

    def commit(self) -> dict:
        """Write the manifest and swap the staging folder into place; returns the manifest."""
        if self.next_frame <= self.last:
            raise BakeIOError("commit() before every frame was written")
        manifest = dict(self.manifest)
        manifest.update({"engine_version": __version__, "file_pattern": self.pattern,
                         "frames": {"first": self.first, "last": self.last, "count": self.total},
                         "files": self.files})
        write_json(self.staging / MANIFEST, manifest)
        old = self.out_dir.parent / f".{self.out_dir.name}.old"
        if old.exists():
            shutil.rmtree(old)
        try:
            if self.out_dir.exists():
                os.replace(self.out_dir, old)
            os.replace(self.staging, self.out_dir)
        except OSError as exc:
            if old.exists() and not self.out_dir.exists():
                os.replace(old, self.out_dir)
            raise BakeIOError(f"could not move the new bake into {self.out_dir}: {exc}") from exc
        shutil.rmtree(old, ignore_errors=True)
        return manifest

    def abort(self) -> None:
        shutil.rmtree(self.staging, ignore_errors=True)


def ldrm_manifest(params: LdrmParams, layout_dict: dict) -> dict:
    return {"kind": "ldrm", "format": "ldrm-radiance-cubemap", "format_version": 1,
            "layout": layout_dict, "fps": params.fps, "seed": params.seed, "parameters": params.to_dict(),
            "pixels": {"type": "half", "channels": ["R", "G", "B"], "colorspace": "Linear Rec.709",
                       "compression": "zip", "interpolation": "linear" if params.border < 2 else "cubic",
                       "normalisation": "solid-angle-weighted mean luminance = level" if params.energy_preserving
                       else "none"}}


def ldrm_frame_bake(params: LdrmParams, out_dir: str | os.PathLike, first: int, last: int,
                    pattern: str = LDRM_PATTERN) -> FrameBake:
    gen = LdrmGenerator(params)

    def compute(frame: int):
        rgb = gen.frame(frame)
        return rgb, {"level": round(gen.level(frame), 9), "mean_luminance": round(gen.mean_luminance(rgb), 9)}

    return FrameBake(out_dir, first, last, pattern, compute, ldrm_manifest(params, gen.layout.to_manifest()))


def bake_ldrm(params: LdrmParams, out_dir: str | os.PathLike, first: int, last: int,
              progress: Progress | None = None, should_cancel: Callable[[], bool] | None = None) -> dict:
    """Bake LDRM frames ``first..last`` of ``params`` into ``out_dir``; returns the manifest."""
    return ldrm_frame_bake(params, out_dir, first, last).run(progress, should_cancel)


def load_manifest(folder: str | os.PathLike) -> dict | None:
    """The manifest of a bake folder, or None if it has none."""
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return None
    return read_json(path)


def iter_frame_paths(folder: str | os.PathLike, manifest: dict) -> Iterator[tuple[int, Path]]:
    for entry in manifest.get("files", []):
        yield int(entry["frame"]), Path(folder) / entry["file"]
