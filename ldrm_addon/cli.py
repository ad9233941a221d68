"""``python -m ldrm_addon``: the engine's command line (no Blender needed).

    python -m ldrm_addon bake-ldrm --out DIR --frames 1-48 --size 64 [--seed S] [--frequency F] ...
    python -m ldrm_addon bake-flame --out DIR --frames 1-48 --width 128 --height 256 --model classic|lbm ...

Every field of :class:`~ldrm_addon.params.LdrmParams` (bake-ldrm) and :class:`~ldrm_addon.flame.FlameParams`
(bake-flame) is an option, documented from the same text as the Blender tooltips. Exit status 0 on success,
2 on bad input, 1 on other failures, with a one-line reason.
"""

from __future__ import annotations

import argparse
import sys
import time

from . import __version__, validate
from .errors import LdrmError, ParameterError
from .flame import FILE_FORMATS, MODELS, FlameParams
from .params import LdrmParams, field_info


def _bool(text: str) -> bool:
    t = text.strip().lower()
    if t in ("1", "true", "yes", "on"):
        return True
    if t in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def add_param_options(parser: argparse.ArgumentParser, cls, skip: tuple[str, ...] = ()) -> None:
    """One ``--name`` option per parameter field, with its help text, unit, range and default."""
    for name, typ, default, md in field_info(cls):
        if name in skip:
            continue
        rng = ""
        if md.get("min") is not None or md.get("max") is not None:
            rng = f" [{md.get('min')}..{md.get('max')}]"
        unit = f" ({md['unit']})" if md.get("unit") else ""
        parser.add_argument(f"--{name.replace('_', '-')}", dest=name, type=_bool if typ is bool else typ,
                            default=default, metavar=typ.__name__.upper(),
                            help=f"{md['help']}{unit}{rng}. Default: {default}")


class _Progress:
    def __init__(self, stream=sys.stderr):
        self.t0 = time.perf_counter()
        self.stream = stream

    def __call__(self, done: int, total: int, frame: int) -> None:
        el = time.perf_counter() - self.t0
        rate = done / el if el > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else 0.0
        print(f"  frame {frame}: {done}/{total} done, {rate:.1f} frames/s, ETA {eta:.1f} s",
              file=self.stream, flush=True)


def _cmd_bake_ldrm(args) -> int:
    from .bake import bake_ldrm
    first, last = validate.parse_frame_range(args.frames)
    values = {name: getattr(args, name) for name, *_ in field_info(LdrmParams)}
    params = LdrmParams(**values)
    progress = None if args.quiet else _Progress()
    manifest = bake_ldrm(params, args.out, first, last, progress=progress)
    lay = manifest["layout"]
    print(f"baked {manifest['frames']['count']} LDRM frame(s) {first}-{last} "
          f"({lay['width']}x{lay['height']} atlas, {params.size}-texel faces) into {args.out}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse's own errors as one ``error: ...`` line and exit status 2, like the engine's."""

    def error(self, message):
        print(f"error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _cmd_bake_flame(args) -> int:
    from .flame import bake_flame
    first, last = validate.parse_frame_range(args.frames)
    values = {name: getattr(args, name) for name, *_ in field_info(FlameParams)}
    params = FlameParams(**values)
    progress = None if args.quiet else _Progress()
    manifest = bake_flame(params, args.out, first, last, file_format=args.format, progress=progress)
    print(f"baked {manifest['frames']['count']} flame frame(s) {first}-{last} ({params.width}x{params.height}, "
          f"model {params.model}, {args.format}) into {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m ldrm_addon",
                                     description="ldrm: Local Dynamic Radiance Maps for fire light "
                                                 "(bakes without Blender).")
    parser.add_argument("--version", action="version", version=f"ldrm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("bake-ldrm", help="bake an animated radiance cube map (EXR atlas per frame + manifest)",
                       description="Bake an animated LDRM radiance cube map: one half-float EXR cube atlas per "
                                   "frame and a manifest.json describing layout, parameters and hashes.")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created; a previous bake there "
                                                                "is replaced only when the new one succeeds)")
    p.add_argument("--frames", required=True, metavar="A-B", help="frame range, e.g. 1-48 (inclusive)")
    p.add_argument("--quiet", action="store_true", help="no per-frame progress lines")
    add_param_options(p, LdrmParams)
    p.set_defaults(func=_cmd_bake_ldrm)
    q = sub.add_parser("bake-flame", help="bake a flame sprite sequence (RGBA EXR or PNG per frame + manifest)",
                       description="Bake a flame sprite sequence, the paper's lattice fire (classic) or a "
                                   "lattice-Boltzmann flame (lbm): one RGBA image per frame and a manifest.json "
                                   "with parameters, alpha convention, flame power per frame and hashes.")
    q.add_argument("--out", required=True, metavar="DIR", help="output folder (created; a previous bake there "
                                                                "is replaced only when the new one succeeds)")
    q.add_argument("--frames", required=True, metavar="A-B", help="frame range, e.g. 1-48 (inclusive)")
    q.add_argument("--format", choices=FILE_FORMATS, default="exr",
                   help="exr: linear half float, premultiplied alpha; png8/png16: sRGB, straight alpha. "
                        "Default: exr")
    q.add_argument("--quiet", action="store_true", help="no per-frame progress lines")
    q.add_argument("--model", choices=MODELS, default=FlameParams().model,
                   help=f"{FlameParams.__dataclass_fields__['model'].metadata['help']}. Default: "
                        f"{FlameParams().model}")
    add_param_options(q, FlameParams, skip=("model",))
    q.set_defaults(func=_cmd_bake_flame)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except LdrmError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted; the previous bake is unchanged", file=sys.stderr)
        return 130
