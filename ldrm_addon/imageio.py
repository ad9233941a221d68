"""Reading and writing frames through OpenImageIO, and the atomic-write and hashing helpers every bake uses.

Every file is written to a temporary name in the same folder and renamed over the target, so a reader (Blender,
a second bake, a crash) never sees a half-written frame. No time stamps go into the files: the same pixels give
the same bytes.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .errors import BakeIOError, ParameterError

__all__ = ["HALF_MAX", "write_image", "read_image", "sha256_file", "write_json", "read_json", "atomic_target"]

#: Largest finite half float (float16): bakes write half-float EXR, so their pixels are clipped to it.
HALF_MAX = 65504.0


def _oiio():
    try:
        import OpenImageIO as oiio
    except ImportError as exc:  # Blender ships it; outside Blender: pip install OpenImageIO
        raise BakeIOError("OpenImageIO is not importable: outside Blender install it with "
                          "'pip install OpenImageIO'") from exc
    return oiio


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()  # mkstemp makes 0600 files; bakes should be as readable as any other file


def _tmp_path(path: Path) -> Path:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    os.chmod(tmp, _FILE_MODE)
    return Path(tmp)


def atomic_target(path: Path):
    """Check that ``path``'s folder exists and is writable, creating it if needed; raise a clear error if not."""
    folder = Path(path).parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BakeIOError(f"cannot create the output folder {folder}: {exc.strerror}; choose a writable folder") \
            from exc
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BakeIOError(f"the output folder {folder} is not writable; choose another folder or fix its "
                          f"permissions")


def write_image(path: str | os.PathLike, pixels: NDArray, bits: str = "half", compression: str = "zip",
                channel_names: tuple[str, ...] | None = None, straight_alpha: bool = False,
                colorspace: str | None = None) -> Path:
    """Write ``pixels`` (height, width, channels), float, to ``path`` atomically.

    ``bits``: 'half' or 'float' for EXR (lossless 'zip' compression by default), 'uint8' or 'uint16' for PNG
    (values are clipped to [0, 1] and rounded). ``straight_alpha``: the RGBA pixels are not premultiplied (PNG
    convention); without it OpenImageIO takes alpha as premultiplied and divides it out when writing a PNG.
    """
    oiio = _oiio()
    path = Path(path)
    px = np.ascontiguousarray(pixels)
    if px.ndim == 2:
        px = px[..., None]
    if px.ndim != 3 or px.shape[2] not in (1, 2, 3, 4):
        raise ParameterError(f"pixels must be (height, width, 1-4 channels), got shape {px.shape}")
    if not np.all(np.isfinite(px)):
        raise ParameterError("refusing to write an image with NaN or infinite pixels")
    fmt = {"half": oiio.HALF, "float": oiio.FLOAT, "uint8": oiio.UINT8, "uint16": oiio.UINT16}.get(bits)
    if fmt is None:
        raise ParameterError(f"bits must be half, float, uint8 or uint16, got {bits!r}")
    if bits in ("uint8", "uint16"):
        scale = 255.0 if bits == "uint8" else 65535.0
        px = np.round(np.clip(px, 0.0, 1.0) * scale).astype(np.uint8 if bits == "uint8" else np.uint16)
    else:
        px = px.astype(np.float32)
    h, w, c = px.shape
    spec = oiio.ImageSpec(w, h, c, fmt)
    if channel_names:
        spec.channelnames = tuple(channel_names)
    spec.attribute("DateTime", "")  # an empty value keeps OpenImageIO from stamping the time: same bytes
    if straight_alpha:
        spec.attribute("oiio:UnassociatedAlpha", 1)
    if colorspace:
        spec.attribute("oiio:ColorSpace", colorspace)
    if path.suffix.lower() == ".exr":
        spec.attribute("compression", compression)
    atomic_target(path)
    tmp = _tmp_path(path)
    try:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise BakeIOError(f"OpenImageIO cannot write {path.suffix} files: {oiio.geterror()}")
        ok = out.open(str(tmp), spec) and out.write_image(px)
        err = out.geterror()
        out.close()
        if not ok:
            raise BakeIOError(f"writing {path} failed: {err}")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def read_image(path: str | os.PathLike) -> NDArray[np.float32]:
    """Read an image as float32 (height, width, channels), top row first."""
    oiio = _oiio()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise BakeIOError(f"cannot read {path}: {oiio.geterror()}")
    try:
        px = inp.read_image(oiio.FLOAT)
        err = inp.geterror()
    finally:
        inp.close()
    if px is None or (hasattr(px, "size") and px.size == 0):
        raise BakeIOError(f"cannot read the pixels of {path}: {err or 'corrupt file'}")
    return np.asarray(px, dtype=np.float32)


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_json(path: str | os.PathLike, data: dict) -> Path:
    """Write ``data`` as sorted, indented JSON atomically (same data, same bytes)."""
    path = Path(path)
    atomic_target(path)
    tmp = _tmp_path(path)
    try:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def read_json(path: str | os.PathLike) -> dict:
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise
    except (OSError, ValueError) as exc:
        raise BakeIOError(f"cannot read {path}: {exc}; re-bake or fix the file") from exc
