"""``python -m ldrm_addon``: the engine's command line (no Blender needed).

    python -m ldrm_addon bake-ldrm --out DIR --frames 1-48 --size 64|auto [--seed S] [--frequency F] ...
    python -m ldrm_addon bake-flame --out DIR --frames 1-48 --width 128 --height 256 --model classic|lbm ...
    python -m ldrm_addon report [--quick]

Commands that need Blender have their front door on the Blender side, beside the code they run:
``blender -c ldrm bake FILE.blend ...`` or, with the bpy module, ``python operators/standalone.py bake FILE.blend
...`` (operators/batch.py); the rendered-wall part of the report is ``python benchmarks/report_render.py``.

Every field of :class:`~ldrm_addon.params.LdrmParams` (bake-ldrm) and :class:`~ldrm_addon.flame.FlameParams`
(bake-flame) is an option, documented from the same text as the Blender tooltips. Exit status 0 on success,
2 on bad input, 1 on other failures, with a one-line reason.
"""

from __future__ import annotations

import argparse
import sys
import time

from . import BAKE_FORMAT, validate
from .errors import LdrmError, ParameterError
from .flame import FILE_FORMATS, MODELS, FlameParams
from .autosize import DEFAULT_TOLERANCE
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


def _size(text: str):
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number of texels or 'auto', got {text!r}") from None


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
    from .bake import ldrm_frame_bake
    first, last = validate.parse_frame_range(args.frames)
    chunk = validate.parse_frame_range(args.chunk) if args.chunk else None
    validate.integer("--jobs", args.jobs, 1, 256)
    values = {name: getattr(args, name) for name, *_ in field_info(LdrmParams)}
    reasons = None
    if values["size"] == "auto":
        from .autosize import choose_size

        # No scene here: the tolerance alone decides (Blender also caps it by what the camera can show).
        values["size"], reasons = choose_size(LdrmParams(**{**values, "size": 8}), args.tolerance)
        if not args.quiet:
            print(f"  Auto Size: {reasons['summary']}", file=sys.stderr)
    params = LdrmParams(**values)
    fb = ldrm_frame_bake(params, args.out, first, last, only=chunk, resume=not args.no_resume, auto_size=reasons)
    if not args.quiet and len(fb.done_files):
        print(f"  {len(fb.done_files)} frame(s) already baked and valid (hash-checked): kept", file=sys.stderr)
    manifest = fb.run(None if args.quiet else _Progress(), jobs=args.jobs)
    if manifest is None:
        print(f"baked frames {chunk[0]}-{chunk[1]} of {first}-{last} into {args.out}; the bake is finished by "
              f"the run that has every frame (run again without --chunk)")
        return 0
    lay = manifest["layout"]
    print(f"baked {manifest['frames']['count']} LDRM frame(s) {first}-{last} "
          f"({lay['width']}x{lay['height']} atlas, {params.size}-texel faces) into {args.out}")
    return 0


def _cmd_report(args) -> int:
    from . import report
    report.run(args.out, quick=args.quick)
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
    if args.lattice_height is not None:
        from .flame_size import rescale

        params = rescale(params, args.lattice_height)  # the same flame on another lattice
    progress = None if args.quiet else _Progress()
    manifest = bake_flame(params, args.out, first, last, file_format=args.format, progress=progress)
    print(f"baked {manifest['frames']['count']} flame frame(s) {first}-{last} ({params.width}x{params.height}, "
          f"model {params.model}, {args.format}) into {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m ldrm_addon",
                     description="ldrm: Local Dynamic Radiance Maps for fire light (bakes without Blender).",
                     epilog="Baking the LDRM lights of a .blend needs Blender: 'blender -c ldrm bake FILE.blend "
                            "...', or with the bpy module 'python operators/standalone.py bake FILE.blend ...'.")
    parser.add_argument("--version", action="version", version=f"ldrm engine, bake format {BAKE_FORMAT}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("bake-ldrm", help="bake an animated radiance cube map (EXR atlas per frame + manifest)",
                       description="Bake an animated LDRM radiance cube map: one half-float EXR cube atlas per "
                                   "frame and a manifest.json describing layout, parameters and hashes.")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created; a previous bake there "
                                                                "is replaced only when the new one succeeds)")
    p.add_argument("--frames", required=True, metavar="A-B", help="frame range, e.g. 1-48 (inclusive)")
    p.add_argument("--quiet", action="store_true", help="no per-frame progress lines")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="worker processes for independent frames (each frame depends only on its number)")
    p.add_argument("--chunk", metavar="C-D", help="render-farm chunk: bake only frames C-D of the range into the "
                                                  "staging folder; the run that has every frame finishes the bake")
    p.add_argument("--no-resume", action="store_true",
                   help="bake every frame again instead of keeping frames already baked and hash-checked")
    add_param_options(p, LdrmParams, skip=("size",))
    size = LdrmParams.__dataclass_fields__["size"]
    p.add_argument("--size", type=_size, default=size.default, metavar="INT|auto",
                   help=f"{size.metadata['help']} [{size.metadata['min']}..{size.metadata['max']}], or 'auto': "
                        f"the smallest size whose max lookup error is under --tolerance. Default: {size.default}")
    p.add_argument("--tolerance", type=float, default=DEFAULT_TOLERANCE, metavar="FLOAT",
                   help=f"with --size auto: the largest allowed lookup error, a fraction of the radiance range. "
                        f"Default: {DEFAULT_TOLERANCE:g}")
    p.set_defaults(func=_cmd_bake_ldrm)
    r = sub.add_parser("report", help="speed against error: time per frame and lookup error per cube size and "
                                      "octave count, and flame lattice size against time and error, as tables, "
                                      "CSV, Markdown and PNG plots",
                       description="Speed against error. LDRM: bake time per frame against the atlas lookup error "
                                   "(max and RMS, relative to the radiance range) per cube size and octave count. "
                                   "Flames: time per frame against the error of the flame's shape and flicker "
                                   "relative to a 4x finer lattice, with a re-seeded reference as noise floor. "
                                   "Sizes over LDRM_MAX_MEMORY_GB are listed as not measured.")
    r.add_argument("--out", default="out/report", metavar="DIR", help="where the CSV, Markdown and PNG go "
                                                                      "(default out/report)")
    r.add_argument("--quick", action="store_true", help="fewer sizes and samples (seconds instead of minutes)")
    r.set_defaults(func=_cmd_report)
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
    q.add_argument("--lattice-height", type=int, metavar="H",
                   help="bake the flame the options describe (at --width x --height) rescaled to a lattice H "
                        "pixels tall: lengths, step counts and rates scale so it stays the same flame "
                        "(what Blender's flame Auto Size does for the size the camera shows)")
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
