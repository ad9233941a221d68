"""The house's shape: no import circles between the extension's modules, repeated code kept in bounds, and every
operator's poll that can fail says why."""

import ast
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("", "operators", "node_groups", "ldrm_addon")  # "" is the extension root (__init__, ui, compat, ...)
MAX_DUPLICATE_PAIRS = 6


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).glob("*.py")):
            stem = path.stem
            name = ".".join(p for p in (pkg, "" if stem == "__init__" else stem) if p)
            out[name] = path
    return out


def import_graph() -> dict[str, set[str]]:
    """module -> the package modules it imports, relative imports anywhere in the file (function-level ones
    included: they close a circle just the same at run time)."""
    mods = _modules()
    graph: dict[str, set[str]] = {name: set() for name in mods}
    for name, path in mods.items():
        here = name.split(".") if name else []
        if path.stem != "__init__":
            here = here[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or node.level == 0:
                continue
            base = here[:len(here) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
            # ``from pkg import mod`` depends on the module; on the package itself only for its own names (a
            # parent package is always initialised before its modules, so that alone closes no circle)
            subs = [c for c in (".".join(p for p in (target, a.name) if p) for a in node.names) if c in mods]
            for cand in subs or [target]:
                ancestor = cand == "" or name.startswith(cand + ".")
                if cand in mods and cand != name and not ancestor:
                    graph[name].add(cand)
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected group of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                out.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_circle():
    assert import_cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circles():
    graph = import_graph()
    assert "operators.eevee_shell" in graph["operators.eevee"]  # the graph sees relative imports
    assert import_cycles(graph) == []


def test_repeated_code_stays_in_bounds():
    """The ``duplicates`` command of the development tools counts pairs of places sharing six or more lines."""
    tool = shutil.which("duplicates")
    if tool is None:
        pytest.skip("the 'duplicates' development command is not on PATH")
    out = subprocess.run([tool, "--repo", str(ROOT), "--most", "40"], capture_output=True, text=True,
                         timeout=120).stdout
    head = re.search(r"(\d+) pairs? of places", out)
    pairs = int(head.group(1)) if head else 0
    assert "incomplete:" not in out, out
    assert head or "no duplicates" in out, out
    assert pairs <= MAX_DUPLICATE_PAIRS, out


def _operator_polls():
    """(file, class name, poll source) of every operator class in the extension whose poll can return False."""
    for path in sorted(ROOT.glob("operators/*.py")) + [ROOT / "ui.py"]:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
            for fn in (n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == "poll"):
                yield path.name, cls.name, fn


def test_every_failing_poll_says_why():
    """A poll that returns False (or a falsy value) calls ``poll_message_set`` first, so a greyed-out button or a
    script's error says what to change. Panels are exempt (a hidden panel needs no message)."""
    found, silent = 0, []
    for fname, cname, fn in _operator_polls():
        if "_PT_" in cname:
            continue
        found += 1
        src = ast.unparse(fn)
        returns = [n for n in ast.walk(fn) if isinstance(n, ast.Return)]
        falsy = [r for r in returns if not (isinstance(r.value, ast.Constant) and r.value.value is True)]
        if falsy and "poll_message_set" not in src:
            silent.append(f"{fname}:{cname}")
    assert found >= 2, "no operator polls found; the scan is broken"
    assert not silent, f"polls that fail without a message: {silent}"
