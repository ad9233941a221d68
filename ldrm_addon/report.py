"""``python -m ldrm_addon report``: speed against error, measured on this machine.

For LDRM cube sizes (16 to 1024) x octave counts, the bake time per frame (compute and file writing) and the
lookup error against the continuous LDRM function (:func:`ldrm_addon.autosize.measure_error`: random directions,
the renderer's face selection and bilinear filtering, max and RMS relative to the radiance range). Printed as a
table, written as CSV and Markdown, and plotted to a PNG (time per frame against max error, log-log). The
rendered-wall level needs Blender and has its own front door beside the renders it makes
(``python benchmarks/report_render.py``: tiny Cycles renders against a high-resolution reference). The flame part
(:mod:`.flame_report`): lattice size against time per frame and against the error of the flame's shape and
flicker relative to a high-resolution lattice, also as table, CSV, Markdown and plot.

This module is a report: the engine never imports it.
"""

from __future__ import annotations

import csv
import dataclasses
import os
import tempfile
import time
from pathlib import Path


from .autosize import measure_error
from .bake import ldrm_frame_bake
from .errors import LdrmError
from .ldrm import estimate_bytes, memory_limit
from .params import LdrmParams

SIZES = (16, 32, 64, 128, 256, 512, 1024)
OCTAVES = (1, 3, 5)
QUICK_SIZES = (16, 32, 64, 128)
QUICK_OCTAVES = (1, 3)


def time_per_frame(params: LdrmParams, frames: int) -> tuple[float, float]:
    """Mean compute and write seconds per frame over ``frames`` frames after a warm-up frame."""
    with tempfile.TemporaryDirectory() as tmp:
        fb = ldrm_frame_bake(params, os.path.join(tmp, "bake"), 1, frames + 1, resume=False)
        fb.step()
        fb.compute_s = fb.write_s = 0.0
        while fb.step():
            pass
        fb.abort()
    return fb.compute_s / frames, fb.write_s / frames


def ldrm_rows(sizes, octaves, frames: int, samples: int, skipped: list | None = None) -> list[dict]:
    """Rows per (octaves, size). Sizes whose generator would exceed the engine's memory limit
    (``LDRM_MAX_MEMORY_GB``) are left out, with the reason appended to ``skipped``."""
    rows = []
    for oc in octaves:
        for size in sizes:
            p = dataclasses.replace(LdrmParams(), size=size, octaves=oc)
            need, limit = estimate_bytes(p), memory_limit()
            if need > limit:
                if skipped is not None:
                    skipped.append(f"face size {size} with {oc} octaves: needs about {need / 2 ** 30:.1f} GB, "
                                   f"over the {limit / 2 ** 30:.1f} GB limit (raise LDRM_MAX_MEMORY_GB to measure it)")
                continue
            tc, tw = time_per_frame(p, frames if size <= 256 else max(2, frames // 4))
            err = measure_error(p, size, samples=samples)
            rows.append({"octaves": oc, "size": size, "compute_ms": 1e3 * tc, "write_ms": 1e3 * tw,
                         "frame_ms": 1e3 * (tc + tw), "max_error": err["max"], "rms_error": err["rms"]})
    return rows


def write_table(rows: list[dict], out: Path, name: str, columns: list[tuple[str, str, str]]) -> str:
    """CSV and Markdown files of ``rows``; returns the Markdown. ``columns``: (key, header, format)."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / f"{name}.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([k for k, _, _ in columns])
        for r in rows:
            w.writerow([r[k] for k, _, _ in columns])
    lines = ["| " + " | ".join(h for _, h, _ in columns) + " |",
             "|" + "|".join("---:" for _ in columns) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(format(r[k], fmt) for k, _, fmt in columns) + " |")
    md = "\n".join(lines) + "\n"
    (out / f"{name}.md").write_text(md)
    return md


# ----- plots: matplotlib, installed with the test and command-line set-up (never inside Blender) -------------

def loglog_plot(path: Path, series: dict[str, list[tuple[float, float, str]]], xlabel: str, ylabel: str,
                title: str, hline: float | None = None, vline: float | None = None,
                hline_label: str = "tolerance", vline_label: str = "") -> Path:
    """Lines of (x, y, point label) per series on log-log axes with a legend, written as a PNG (matplotlib).
    ``hline``/``vline``: a dashed reference line, e.g. the error tolerance."""
    try:
        import matplotlib
    except ImportError as exc:
        raise LdrmError("the report's plots need matplotlib (outside Blender): run scripts/bootstrap.sh, or "
                        "pip install matplotlib") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.8), dpi=120)
    try:
        for name, pts in series.items():
            pts = [p for p in pts if p[0] > 0 and p[1] > 0]
            if not pts:
                continue
            line, = ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", markersize=4, label=name)
            for x, y, label in pts:
                if label:
                    ax.annotate(label, (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7,
                                color=line.get_color())
        if hline:
            ax.axhline(hline, color="0.3", linestyle="--", linewidth=1, label=f"{hline_label} {hline:g}")
        if vline:
            ax.axvline(vline, color="0.3", linestyle=":", linewidth=1, label=vline_label or f"{vline:g}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="major", color="0.85")
        ax.grid(True, which="minor", color="0.94", linewidth=0.5)
        ax.legend(fontsize=8, frameon=False)
        fig.tight_layout()
        path.parent.mkdir(parents=True, exist_ok=True)
        # Fixed metadata: the same numbers give the same bytes.
        fig.savefig(path, metadata={"Software": None})
    finally:
        plt.close(fig)
    return path


LDRM_COLUMNS = [("octaves", "octaves", "d"), ("size", "face size", "d"), ("compute_ms", "compute ms", ".2f"),
                ("write_ms", "write ms", ".2f"), ("frame_ms", "frame ms", ".2f"),
                ("max_error", "max error", ".2e"), ("rms_error", "RMS error", ".2e")]


def run(out: str | os.PathLike, quick: bool = False, include_flame: bool = True, stream=None) -> dict:
    import sys

    stream = stream or sys.stdout
    out = Path(out)
    sizes, octaves = (QUICK_SIZES, QUICK_OCTAVES) if quick else (SIZES, OCTAVES)
    t0 = time.perf_counter()
    skipped: list[str] = []
    rows = ldrm_rows(sizes, octaves, frames=4 if quick else 12, samples=5000 if quick else 20000, skipped=skipped)
    md = write_table(rows, out, "ldrm_speed_error", LDRM_COLUMNS)
    if skipped:
        md += "\n" + "".join(f"Not measured: {s}.\n" for s in skipped)
        (out / "ldrm_speed_error.md").write_text(md)
    print("LDRM bake: time per frame against lookup error (relative to the radiance range)\n", file=stream)
    print(md, file=stream)
    series = {f"{oc} octave{'s' if oc > 1 else ''}": [(r["frame_ms"], r["max_error"], str(r["size"]))
                                                       for r in rows if r["octaves"] == oc] for oc in octaves}
    plot = loglog_plot(out / "ldrm_speed_error.png", series, "time per frame (ms)", "max error",
                       "LDRM: time per frame against max lookup error (labels: face size)", hline=1e-3)
    result = {"ldrm": rows, "plot": str(plot), "skipped": skipped}
    if include_flame:
        from .flame_report import flame_rows

        frows, fcols = flame_rows(quick)
        fmd = write_table(frows, out, "flame_speed_error", fcols)
        print("Flame lattice: size against time and error (heat in [0, 1]; against the largest lattice, and "
              "that against another seed: the noise floor)\n", file=stream)
        print(fmd, file=stream)
        fseries = {}
        for r in frows:
            if r["mean_rms"] > 0:
                name = r["model"] + (" noise floor" if "seed" in r["size"] else "")
                fseries.setdefault(name, []).append((r["frame_ms"], r["mean_rms"],
                                                     "" if "seed" in r["size"] else r["size"]))
        result["flame_plot"] = str(loglog_plot(
            out / "flame_speed_error.png", fseries, "time per frame (ms)", "RMS error of the mean flame",
            "Flame: time per frame against shape error (labels: lattice)"))
        result["flame"] = frows
    print(f"written to {out} in {time.perf_counter() - t0:.0f} s", file=stream)
    return result
