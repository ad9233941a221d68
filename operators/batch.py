"""Batch baking without the UI: ``blender -c ldrm bake FILE.blend ...``, or the same with the bpy module,
``python operators/standalone.py bake FILE.blend ...``.

    blender -c ldrm bake FILE.blend [--frames A-B] [--lights NAME ...] [--jobs N] [--save] [--chunk C-D]
                                    [--scene NAME] [--quiet] [--farm-progress]

Bakes the LDRM maps of the file's LDRM point lights (all enabled ones, or those named) over the scene's frame
range (or ``--frames``) and the flames of those that have one, attaches them, writes the dancing-shadow keys,
and saves the file with ``--save``. A light that shares another light's bake (*Share Bake Of*) is baked as that
light, and naming a light also bakes the flames of the lights that share its bake.
Exit status 0 on success; otherwise a one-line ``error: ...`` saying what to change (2 for bad input).

Render-farm chunks: ``--chunk C-D`` bakes only frames C..D of the bake and stops (nothing is attached or
saved); frames land, hash-checked, in the bake's staging folder. Run the same command without ``--chunk``
afterwards (the farm job's last task): it finds every frame already baked, verifies the hashes, and commits,
attaches and saves. Any frame range baked alone gives the same bytes as the same frames of a full bake.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import bpy

from ..ldrm_addon import validate
from ..ldrm_addon.bake import LDRM_PATTERN, ldrm_frame_bake
from ..ldrm_addon.errors import LdrmError, ParameterError
from ..node_groups import light_tree
from .common import bake_folder, bake_objects, claim_own_bake, is_point_light, ldrm_light_objects, sharers
from .flame import bake_flame_for
from .finish import map_finished
from .scene_needs import resolve_params

COMMAND = "ldrm"


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ParameterError(message)


def build_parser(prog: str = "blender -c ldrm") -> argparse.ArgumentParser:
    parser = _Parser(prog=prog, description="Bake ldrm's LDRM maps of a .blend file without the UI.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    p = sub.add_parser("bake", help="bake and attach the LDRM lights of a .blend file",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("blend", metavar="FILE.blend", help="the .blend file to bake")
    p.add_argument("--frames", metavar="A-B", help="frame range to bake (default: the scene's frame range)")
    p.add_argument("--lights", nargs="+", metavar="NAME", help="bake only these light objects (default: every "
                                                              "point light with LDRM enabled)")
    p.add_argument("--jobs", type=int, default=1, metavar="N", help="worker processes for independent frames")
    p.add_argument("--save", action="store_true", help="save the .blend after attaching the bakes")
    p.add_argument("--chunk", metavar="C-D", help="render-farm chunk: bake only these frames of the range, "
                                                  "then stop (a run without --chunk finishes the bake)")
    p.add_argument("--scene", metavar="NAME", help="scene to bake (default: the file's active scene)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--farm-progress", action="store_true", help="also one 'Time: ...' line per frame baked, "
                                                               "which the Flamenco Worker counts as a task step")
    return parser


class TextProgress:
    r"""Frames done and total, rate and ETA, one line per update, at most every ``interval`` seconds.

    With ``steps`` (``--farm-progress``) also one ``Time: MM:SS.ss (...)`` line per frame computed, whatever the
    interval: the form of the line Blender prints per rendered frame, which the Flamenco Worker counts as one task
    step (each line matching ``(?:^|(?:render\s+\|\s+))Time: ([0-9:.]+)``, in Flamenco's
    internal/worker/command_blender.go). The time is that frame's share of the time since the previous step
    line."""

    def __init__(self, label: str, stream=None, interval: float = 0.5, steps: bool = False):
        self.label, self.stream, self.interval, self.steps = label, stream, interval, steps
        self.t0 = time.perf_counter()
        self._last = -1e9
        self._stepped, self._t_step = 0, self.t0

    def __call__(self, done: int, total: int, frame: int) -> None:
        now = time.perf_counter()
        out = self.stream or sys.stdout
        if self.steps and done > self._stepped:
            each = (now - self._t_step) / (done - self._stepped)
            minutes, seconds = divmod(each, 60.0)
            for n in range(self._stepped + 1, done + 1):
                print(f"Time: {int(minutes):02d}:{seconds:05.2f} ({self.label}: {n}/{total})", file=out)
            self._stepped, self._t_step = done, now
            out.flush()
        if done < total and now - self._last < self.interval:
            return
        self._last = now
        el = now - self.t0
        rate = done / el if el > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else float("nan")
        print(f"{self.label}: {done}/{total} frames, {rate:.1f} frames/s, ETA {eta:.0f} s", file=out, flush=True)


def _open(path: str):
    path = os.path.abspath(path)
    if not os.path.isfile(path):
        raise ParameterError(f"{path} does not exist; give the path of a .blend file")
    # use_scripts=False: batch bakes run with auto-run off; ldrm needs no scripts in the file (no drivers).
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False, use_scripts=False)


def _select_lights(scene, names: list[str] | None) -> list:
    """The light objects named (or every enabled LDRM light), one per light data."""
    if not names:
        objs = ldrm_light_objects(scene)
        if not objs:
            raise ParameterError(f"{os.path.basename(bpy.data.filepath)} has no point light with LDRM enabled; "
                                 f"enable LDRM on a point light (Light Properties > LDRM Fire Light) or name "
                                 f"lights with --lights")
        return objs
    out = []
    for name in names:
        obj = scene.objects.get(name)
        if obj is None:
            raise ParameterError(f"scene '{scene.name}' has no object named '{name}'; check --lights")
        if not is_point_light(obj):
            kind = obj.data.type.lower() + " light" if obj.type == "LIGHT" else obj.type.lower()
            raise ParameterError(f"'{name}' is a {kind}; LDRM needs a point light")
        if obj.data not in [o.data for o in out]:
            out.append(obj)
    return out


def bake_file(args) -> int:
    _open(args.blend)
    scene = bpy.data.scenes.get(args.scene) if args.scene else bpy.context.scene
    if scene is None:
        raise ParameterError(f"no scene named '{args.scene}'; check --scene")
    first, last = validate.parse_frame_range(args.frames) if args.frames else (scene.frame_start, scene.frame_end)
    chunk = validate.parse_frame_range(args.chunk) if args.chunk else None
    jobs = validate.integer("--jobs", args.jobs, 1, 256)
    named = _select_lights(scene, args.lights)
    objs = bake_objects(scene, named)  # a light that shares another's bake (Share Bake Of) stands for that one
    # every light's own flame, once a light data: the named ones', and those of the lights that share a baked
    # light's map (one fire, baked by one task)
    fire = [o for src in objs for o in sorted(scene.objects, key=lambda o: o.name) if o.data in sharers(src.data)]
    flames = []
    for o in named + objs + fire:
        if getattr(o.data, "ldrm_flame", None) is not None and o.data.ldrm_flame.enabled and \
                o.data not in [f.data for f in flames]:
            flames.append(o)
    finished = []
    # Everything (LDRM, flames, dancing-shadow keys) follows the scene's range: use --frames for this run only.
    saved_range = scene.frame_start, scene.frame_end
    scene.frame_start, scene.frame_end = first, last
    try:
        _bake_lights(args, scene, objs, first, last, chunk, jobs, finished, flames)
    finally:
        scene.frame_start, scene.frame_end = saved_range
    if chunk is not None:
        print(f"baked chunk {chunk[0]}-{chunk[1]} of {len(objs)} light(s); run without --chunk to finish",
              flush=True)
        return 0
    if args.save:
        bpy.ops.wm.save_mainfile()
    print(f"baked {', '.join(finished)} (frames {first}-{last})" + (f"; saved {bpy.data.filepath}"
                                                                    if args.save else ""), flush=True)
    return 0


def _bake_lights(args, scene, objs, first, last, chunk, jobs, finished, flames=None) -> None:
    """Bake ``objs``' maps (all of them, or ``chunk``), then, unless a chunk, ``flames`` (default: the flames of
    ``objs``); the names of what was finished go to ``finished``."""
    if flames is None:
        flames = [o for o in objs if getattr(o.data, "ldrm_flame", None) is not None and o.data.ldrm_flame.enabled]
    for obj in objs:
        light = obj.data
        claimed = claim_own_bake(light)
        if claimed and not args.quiet:
            print(f"{obj.name} LDRM: a copy of another light's, now with its own " + ", ".join(claimed), flush=True)
        params, reasons = resolve_params(obj, scene)
        folder = bake_folder(light)
        if reasons is not None and not args.quiet:
            print(f"{obj.name} LDRM: auto size {reasons['summary']}", flush=True)
        fb = ldrm_frame_bake(params, folder, first, last, only=chunk, auto_size=reasons)
        label = f"{obj.name} LDRM"
        if fb.reused and not args.quiet:
            print(f"{label}: {fb.reused} frame(s) reused from the previous bake", flush=True)
        if fb.total and not args.quiet:
            print(f"{label}: baking {fb.total} frame(s) into {folder}", flush=True)
        progress = None if args.quiet else TextProgress(label, steps=args.farm_progress)
        manifest = fb.run(progress, jobs=jobs, commit=chunk is None)
        if manifest is None:
            continue
        map_finished(light, scene, light_tree.bake_first_file(folder, LDRM_PATTERN, first), params.size,
                     params.border, first, last - first + 1, first, sequence=True)
        finished.append(obj.name)
    if chunk is not None:
        return  # flames are sequential simulations: one task per light, baked by the finishing run
    for obj in flames:
        bake_flame_for(obj, scene, progress=None if args.quiet else TextProgress(f"{obj.name} flame",
                                                                             steps=args.farm_progress))
        finished.append(f"{obj.name} flame")


def run(argv: list[str], prog: str = "blender -c ldrm") -> int:
    """Run a batch command; returns the exit status (errors print one ``error:`` line to stderr)."""
    try:
        args = build_parser(prog).parse_args(argv)
        return bake_file(args)
    except ParameterError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return 2
    except (LdrmError, RuntimeError, OSError) as exc:
        msg = str(exc).strip().splitlines()
        print(f"error: {msg[-1] if msg else type(exc).__name__}", file=sys.stderr, flush=True)
        return 1
    except SystemExit as exc:  # --help
        return int(exc.code or 0)


def cli_command(argv: list[str]) -> int:
    """Entry point of ``blender -c ldrm ...`` (bpy.utils.register_cli_command)."""
    return run(list(argv))


_handle = None


def register():
    global _handle
    if hasattr(bpy.utils, "register_cli_command"):
        _handle = bpy.utils.register_cli_command(COMMAND, cli_command)


def unregister():
    global _handle
    if _handle is not None:
        bpy.utils.unregister_cli_command(_handle)
        _handle = None
