"""Baking frame sequences to a folder: staging, hashing, the manifest, and the swap that keeps the last good bake.

A bake writes its frames into a hidden staging folder beside the target (``.<name>.partial``), then the manifest,
then swaps the staging folder into place with two renames. Until that swap the previous bake is untouched, so a
cancelled or failed bake never replaces a good one.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import sys
import time
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

from . import BAKE_FORMAT, naming, validate
from .errors import BakeIOError, CancelledError, ParameterError
from .imageio import atomic_target, read_json, sha256_file, write_image, write_json
from .ldrm import LdrmGenerator
from .params import LdrmParams

__all__ = ["MANIFEST", "LDRM_PATTERN", "FrameBake", "bake_ldrm", "frame_file", "write_frame", "load_manifest"]

# File and folder names have one authority, naming.py; the bake uses (and re-exports) its names.
MANIFEST = naming.MANIFEST
LDRM_PATTERN = naming.LDRM_PATTERN
frame_file = naming.frame_file

Progress = Callable[[int, int, int], None]  # (frames done, frames total, frame just written)


def write_frame(folder: str | os.PathLike, pattern: str, frame: int, pixels: np.ndarray, extra: dict, bits: str,
                write_options: dict | None = None) -> dict:
    """Write one frame of a bake into ``folder`` and return its journal/manifest entry (file name, SHA-256 and
    ``extra``). The one place any bake writes a frame: serial and parallel, LDRM and flame, so the bits and
    every ``write_options`` keyword of :func:`~.imageio.write_image` (compression, straight alpha, colour space)
    apply to every frame alike."""
    name = frame_file(pattern, frame)
    path = Path(folder) / name
    write_image(path, pixels, bits=bits, **(write_options or {}))
    return {"frame": frame, "file": name, "sha256": sha256_file(path), **extra}


def job_key(manifest: dict, pattern: str, bits: str) -> str:
    """What decides a bake's frame files: everything in its manifest except the frame list. Two bakes with the
    same key produce the same bytes for the same frame, so frames can be reused between them."""
    core = {k: v for k, v in manifest.items() if k not in ("files", "frames", "job_key", "auto_size")}
    core.update({"file_pattern": pattern, "bits": bits, "bake_format": BAKE_FORMAT})
    return hashlib.sha256(json.dumps(core, sort_keys=True, allow_nan=False).encode()).hexdigest()


class FrameBake:
    """One bake, frame by frame, so a caller (a modal operator, the CLI) can show progress and stop between frames.

    ``compute(frame) -> (pixels, extra)`` gives the pixels of a frame and a dict of per-frame values for the
    manifest. Call :meth:`step` until it returns False, then :meth:`commit`; or :meth:`abort` to drop the staging
    folder and keep the previous bake.

    Resume: every frame written to the staging folder is recorded, with its SHA-256, in a journal there. A bake
    started again with the same parameters (the same :func:`job_key`) keeps every recorded frame whose file still
    has that hash and computes only the rest; frames of a previous finished bake in ``out_dir`` with the same key
    are reused the same way. ``only`` restricts the frames this process computes (a render-farm chunk); the bake
    can be committed once every frame ``first..last`` is present, by whichever process gets there.
    """

    def __init__(self, out_dir: str | os.PathLike, first: int, last: int, pattern: str,
                 compute: Callable[[int], tuple[np.ndarray, dict]], manifest: dict, bits: str = "half",
                 only: tuple[int, int] | None = None, resume: bool = True, worker: tuple | None = None,
                 write_options: dict | None = None):
        self.first, self.last = validate.frame_range(first, last)
        frame_file(pattern, self.first)
        self.out_dir = Path(out_dir).absolute()
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise BakeIOError(f"{self.out_dir} is a file, not a folder; choose a folder for the bake")
        self._check_foreign(self.out_dir)
        lo, hi = validate.frame_range(*only) if only is not None else (self.first, self.last)
        if lo < self.first or hi > self.last:
            raise ParameterError(f"the chunk {lo}-{hi} lies outside the bake's frames {self.first}-{self.last}")
        try:
            atomic_target(self.out_dir)  # the folder that will hold the bake folder
        except BakeIOError as exc:
            raise BakeIOError(f"cannot bake into {self.out_dir}: {exc}") from exc
        self.staging = Path(naming.staging_folder(self.out_dir))
        self.pattern, self.compute, self.bits, self.worker = pattern, compute, bits, worker
        self.write_options = dict(write_options or {})  # extra write_image keywords (e.g. straight alpha)
        self.manifest = dict(manifest)
        self.key = job_key(self.manifest, pattern, bits)
        self.done_files: dict[int, dict] = {}
        self.reused = 0
        self._prepare_staging(resume)
        if resume:
            self._reuse_previous()
        self.todo = [f for f in range(lo, hi + 1) if f not in self.done_files]
        self._todo_total = len(self.todo)
        self._journal = self.staging / f"journal-{socket.gethostname()}-{os.getpid()}.jsonl"
        self.compute_s = 0.0
        self.write_s = 0.0

    # ----- staging and resume ---------------------------------------------------------------------------
    def _prepare_staging(self, resume: bool) -> None:
        job = self.staging / "job.json"
        if self.staging.exists():
            same = False
            if resume and job.is_file():
                try:
                    same = read_json(job).get("job_key") == self.key
                except BakeIOError:
                    same = False
            if not same:  # another job's (or a corrupt) leftover: start clean so no stale frame is swapped in
                shutil.rmtree(self.staging)
        try:
            atomic_target(job)
        except BakeIOError as exc:
            raise BakeIOError(f"cannot bake into {self.out_dir}: its folder is not writable ({exc.__cause__ or exc}); "
                              f"choose a writable folder") from exc
        self._remove_temporaries()
        if not job.is_file():
            write_json(job, {"job_key": self.key, "file_pattern": self.pattern})
        self._load_journals()

    def _remove_temporaries(self) -> None:
        """Half-written files of a killed writer (atomic writes leave only these hidden temporaries)."""
        for p in self.staging.glob(".*.tmp*"):
            p.unlink(missing_ok=True)

    def _load_journals(self) -> None:
        """Adopt every journalled frame whose file is still there with the recorded hash."""
        for jf in sorted(self.staging.glob("journal-*.jsonl")):
            for line in jf.read_text(encoding="utf-8").splitlines():
                try:
                    entry = json.loads(line)
                    frame = int(entry["frame"])
                except (ValueError, KeyError, TypeError):
                    continue  # a line cut short by a kill: that frame is simply baked again
                path = self.staging / entry.get("file", "")
                if (self.first <= frame <= self.last and frame not in self.done_files and path.is_file()
                        and entry.get("file") == frame_file(self.pattern, frame)
                        and sha256_file(path) == entry.get("sha256")):
                    self.done_files[frame] = entry

    def _reuse_previous(self) -> None:
        """Link valid frames of the finished bake in ``out_dir`` into staging when its key is ours."""
        try:
            old = load_manifest(self.out_dir)
        except BakeIOError:
            return
        if not old or old.get("job_key") != self.key:
            return
        entries = []
        for entry in old.get("files", []):
            frame = int(entry.get("frame", self.first - 1))
            src = self.out_dir / str(entry.get("file", ""))
            if not (self.first <= frame <= self.last) or frame in self.done_files or not src.is_file():
                continue
            if entry.get("file") != frame_file(self.pattern, frame) or sha256_file(src) != entry.get("sha256"):
                continue  # missing or corrupt on disk: bake that frame again
            dst = self.staging / entry["file"]
            dst.unlink(missing_ok=True)
            try:
                os.link(src, dst)
            except OSError:
                shutil.copyfile(src, dst)
            self.done_files[frame] = dict(entry)
            entries.append(dict(entry))
            self.reused += 1
        if entries:
            self._append_journal(entries, self.staging / f"journal-reused-{os.getpid()}.jsonl")

    def _append_journal(self, entries: list[dict], path: Path | None = None) -> None:
        with open(path or self._journal, "a", encoding="utf-8") as f:
            for e in entries:
                f.write(json.dumps(e, sort_keys=True) + "\n")
            f.flush()
            os.fsync(f.fileno())

    @staticmethod
    def _check_foreign(folder: Path) -> None:
        if folder.is_dir():
            foreign = [p.name for p in folder.iterdir() if not naming.is_bake_file(p.name)]
            if foreign:
                raise BakeIOError(f"{folder} holds files that are not part of a bake ({', '.join(sorted(foreign)[:3])}"
                                  f"{'...' if len(foreign) > 3 else ''}); choose an empty or bake-only folder")

    # ----- progress -------------------------------------------------------------------------------------
    @property
    def total(self) -> int:
        """Frames this process bakes (those not already valid on disk)."""
        return self._todo_total

    @property
    def done(self) -> int:
        return self._todo_total - len(self.todo)

    @property
    def next_frame(self) -> int:
        return self.todo[0] if self.todo else self.last + 1

    @property
    def files(self) -> list[dict]:
        return [self.done_files[f] for f in sorted(self.done_files)]

    # ----- baking ---------------------------------------------------------------------------------------
    def _write(self, frame: int, pixels: np.ndarray, extra: dict) -> dict:
        return write_frame(self.staging, self.pattern, frame, pixels, extra, self.bits, self.write_options)

    def step(self) -> bool:
        """Compute and write the next frame; False once every frame of this process is written."""
        if not self.todo:
            return False
        f = self.todo[0]
        t0 = time.perf_counter()
        pixels, extra = self.compute(f)
        t1 = time.perf_counter()
        entry = self._write(f, pixels, extra)
        self.write_s += time.perf_counter() - t1
        self.compute_s += t1 - t0
        self._append_journal([entry])
        self.done_files[f] = entry
        self.todo.pop(0)
        return bool(self.todo)

    def run(self, progress: Progress | None = None, should_cancel: Callable[[], bool] | None = None,
            jobs: int = 1, commit: bool = True) -> dict | None:
        """Bake every frame of this process, then commit (unless ``commit`` is False or frames of other
        processes are still missing). A cancelled or failed bake leaves the previous bake in place and keeps the
        frames written so far in staging, so running again resumes."""
        try:
            jobs = validate.integer("jobs", jobs, 1, 256)
            if jobs > 1 and self.worker is not None and len(self.todo) > 1:
                self._run_parallel(jobs, progress, should_cancel)
            else:
                while self.todo:
                    if should_cancel is not None and should_cancel():
                        raise CancelledError("bake cancelled; the previous bake is unchanged and the frames baked "
                                             "so far are kept for the next run")
                    self.step()
                    if progress is not None:
                        progress(self.done, self.total, self.next_frame - 1 if self.todo else self.last)
        except BaseException:
            if not self.done_files:  # nothing worth resuming from: leave no empty staging folder behind
                self.abort()
            raise
        if not commit:
            return None
        self._load_journals()  # frames other processes (farm chunks) finished meanwhile
        if len(self.done_files) < self.last - self.first + 1:
            return None
        return self.commit()

    def _run_parallel(self, jobs: int, progress, should_cancel) -> None:
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        # Contiguous chunks, handed out in order: each worker's generator (kept between its chunks) then reuses
        # its noise layers for frames in a row.
        n = max(1, min(-(-len(self.todo) // (jobs * 4)), 48))
        chunks = [self.todo[i:i + n] for i in range(0, len(self.todo), n)]
        kind, spec = self.worker
        ctx = mp.get_context("spawn")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
            work = _worker_entry()
            pending = {pool.submit(work, kind, spec, str(self.staging), self.pattern, self.bits, c,
                                   self.write_options) for c in chunks}
            try:
                while pending:
                    finished, pending = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        entries, t_compute, t_write = fut.result()
                        self.compute_s += t_compute
                        self.write_s += t_write
                        self._append_journal(entries)
                        for e in entries:
                            self.done_files[e["frame"]] = e
                            self.todo.remove(e["frame"])
                        if progress is not None:
                            progress(self.done, self.total, entries[-1]["frame"])
                    if should_cancel is not None and should_cancel():
                        raise CancelledError("bake cancelled; the previous bake is unchanged and the frames "
                                             "baked so far are kept for the next run")
            except BaseException:
                for fut in pending:
                    fut.cancel()
                raise

    def commit(self) -> dict:
        """Check every frame, write the manifest and swap the staging folder into place; returns the manifest."""
        missing = [f for f in range(self.first, self.last + 1) if f not in self.done_files]
        if missing:
            raise BakeIOError(f"{len(missing)} frame(s) are not baked yet (first missing: {missing[0]}); bake them "
                              f"before finishing")
        for entry in self.files:
            if sha256_file(self.staging / entry["file"]) != entry["sha256"]:
                raise BakeIOError(f"{entry['file']} changed on disk after it was baked; bake again")
        manifest = dict(self.manifest)
        manifest.update({"bake_format": BAKE_FORMAT, "file_pattern": self.pattern, "job_key": self.key,
                         "frames": {"first": self.first, "last": self.last, "count": self.last - self.first + 1},
                         "files": self.files})
        for p in list(self.staging.glob("journal-*.jsonl")) + [self.staging / "job.json"]:
            p.unlink(missing_ok=True)
        self._remove_temporaries()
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
        """Drop the staging folder (and with it the frames baked so far); the previous bake stays."""
        shutil.rmtree(self.staging, ignore_errors=True)


_WORKER_CACHE: dict = {}


def _make_compute(kind: str, spec: dict):
    """Rebuild a frame function in a worker process from plain data (closures do not cross processes). The
    generator is kept for the worker's next chunk, so its noise layers are built once per worker, not per chunk."""
    key = (kind, json.dumps(spec, sort_keys=True))
    if key not in _WORKER_CACHE:
        if kind != "ldrm":
            raise ParameterError(f"no parallel worker for bakes of kind {kind!r}")
        _WORKER_CACHE.clear()
        gen = LdrmGenerator(LdrmParams.from_dict(spec))
        _WORKER_CACHE[key] = lambda frame: _ldrm_frame(gen, frame)
    return _WORKER_CACHE[key]


def _worker_entry():
    """``_bake_frames`` as the top-level module ``ldrm_addon.bake``, which a fresh worker process can import.

    Inside Blender this engine is ``bl_ext.<repo>.ldrm.ldrm_addon`` (or a package loaded by path), names a spawned
    interpreter cannot import; with the extension's folder on ``sys.path`` (which spawn passes on to workers) the
    engine is importable on its own, numpy and OpenImageIO being all it needs.
    """
    import importlib

    root = str(Path(__file__).resolve().parent.parent)
    if root not in sys.path:
        sys.path.append(root)
    return importlib.import_module("ldrm_addon.bake")._bake_frames


def _bake_frames(kind: str, spec: dict, staging: str, pattern: str, bits: str, frames: list[int],
                 write_options: dict | None = None):
    compute = _make_compute(kind, spec)
    entries, t_compute, t_write = [], 0.0, 0.0
    for f in frames:
        t0 = time.perf_counter()
        pixels, extra = compute(f)
        t1 = time.perf_counter()
        entries.append(write_frame(staging, pattern, f, pixels, extra, bits, write_options))
        t_write += time.perf_counter() - t1
        t_compute += t1 - t0
    return entries, t_compute, t_write


def _ldrm_frame(gen: LdrmGenerator, frame: int):
    rgb = gen.frame(frame)
    return rgb, {"level": round(gen.level(frame), 9), "mean_luminance": round(gen.mean_luminance(rgb), 9)}


def ldrm_manifest(params: LdrmParams, layout_dict: dict) -> dict:
    return {"kind": "ldrm", "format": "ldrm-radiance-cubemap", "format_version": 1,
            "layout": layout_dict, "fps": params.fps, "seed": params.seed, "parameters": params.to_dict(),
            "pixels": {"type": "half", "channels": ["R", "G", "B"], "colorspace": "Linear Rec.709",
                       "compression": "zip", "interpolation": "linear" if params.border < 2 else "cubic",
                       # part of the job key: frames baked with another mapping of cool colours are not reused
                       "colour_gamut": "hue (CIELAB lightness and hue kept, blackbody.blackbody_rec709)",
                       "normalisation": "solid-angle-weighted mean luminance = level" if params.energy_preserving
                       else "none"}}


def ldrm_frame_bake(params: LdrmParams, out_dir: str | os.PathLike, first: int, last: int,
                    pattern: str = LDRM_PATTERN, only: tuple[int, int] | None = None,
                    resume: bool = True, auto_size: dict | None = None,
                    write_options: dict | None = None) -> FrameBake:
    """``auto_size``: how the size was chosen (:func:`ldrm_addon.autosize.choose_size`), for the manifest.
    ``write_options``: extra :func:`~.imageio.write_image` keywords for every frame (e.g. ``compression``)."""
    gen = LdrmGenerator(params)
    manifest = ldrm_manifest(params, gen.layout.to_manifest())
    if auto_size is not None:
        manifest["auto_size"] = auto_size
    if write_options:
        manifest["pixels"] = {**manifest["pixels"], "write_options": dict(sorted(write_options.items()))}
    return FrameBake(out_dir, first, last, pattern, lambda frame: _ldrm_frame(gen, frame), manifest, only=only,
                     resume=resume, worker=("ldrm", params.to_dict()), write_options=write_options)


def bake_ldrm(params: LdrmParams, out_dir: str | os.PathLike, first: int, last: int,
              progress: Progress | None = None, should_cancel: Callable[[], bool] | None = None,
              jobs: int = 1, only: tuple[int, int] | None = None, resume: bool = True,
              commit: bool = True, write_options: dict | None = None) -> dict | None:
    """Bake LDRM frames ``first..last`` of ``params`` into ``out_dir``; returns the manifest (None while frames
    of other chunks are still missing)."""
    fb = ldrm_frame_bake(params, out_dir, first, last, only=only, resume=resume, write_options=write_options)
    return fb.run(progress, should_cancel, jobs=jobs, commit=commit)


def load_manifest(folder: str | os.PathLike) -> dict | None:
    """The manifest of a bake folder, or None if it has none."""
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return None
    return read_json(path)


def iter_frame_paths(folder: str | os.PathLike, manifest: dict) -> Iterator[tuple[int, Path]]:
    for entry in manifest.get("files", []):
        yield int(entry["frame"]), Path(folder) / entry["file"]
