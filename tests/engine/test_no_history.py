"""The repository describes the product, not how it was made: no git-tracked text file (code, comments,
docstrings, tests, docs, README) cites a tracker ticket by number, a period of work, or a narrative of
abandoned attempts. That story belongs in the commit messages; a comment says what the code does and why, and a
fitted constant points at its data and at the script that re-measures it.

Plain Python (no bpy), one pass over ``git ls-files``: well under a second for the whole repository.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Not prose: images, Blender files, arrays, measured data tables, archives.
SKIP_SUFFIXES = frozenset({".png", ".jpg", ".jpeg", ".gif", ".webp", ".exr", ".hdr", ".tif", ".tiff", ".blend",
                           ".blend1", ".npz", ".npy", ".csv", ".gz", ".zip", ".pdf", ".whl", ".pyc", ".so"})

# The words are assembled from pieces so that this file's own source matches none of the patterns below.
_TICKET = "is" + "sue"
_PERIOD = "ses" + "sion"
_ATTEMPT = "tri" + "ed"

# (what it is, pattern): a ticket number ("<ticket> 13", "<ticket> #5", "<tickets> 2 and 6", a heading slug
# "<ticket>-13"), a period of work (any word starting with the period word, in any case, outside ALLOWED), and
# the attempts narrative ("<Attempted>:", "were <attempted>", "<attempted> and not kept").
FORBIDDEN = (
    ("ticket number", re.compile(r"\b" + _TICKET + r"s?[\s_#-]*(?:no\.?\s*)?#?\d", re.IGNORECASE)),
    ("work period", re.compile(r"\b" + _PERIOD, re.IGNORECASE)),
    ("attempts narrative", re.compile(r"\b" + _ATTEMPT + r"\b", re.IGNORECASE)),
)

# The only legitimate uses of the period word, removed from a line before it is checked: pytest's fixture scope,
# Blender's ID property ``<period>_uid``, and the Cycles render-function regex of
# benchmarks/bench_cycles_instructions.py, which names the C++ class (``|<Period>|``).
ALLOWED = (
    re.compile(r"""scope\s*=\s*(["'])""" + _PERIOD + r"\1"),
    re.compile(r"\b" + _PERIOD + r"_uid\b"),
    re.compile(r"\|" + _PERIOD.capitalize() + r"\|"),
)


def offences(line: str) -> list[str]:
    """What a line of text cites that the repository must not: a list of kinds, empty when the line is clean."""
    for allowed in ALLOWED:
        line = allowed.sub(" ", line)
    return [kind for kind, pattern in FORBIDDEN if pattern.search(line)]


def tracked_text_files(root: Path) -> list[Path]:
    """The git-tracked files under ``root`` that are text: by suffix, then no NUL byte in the first 8 KiB."""
    out = subprocess.run(["git", "-C", str(root), "ls-files", "-z"], capture_output=True, check=True).stdout
    files = []
    for name in out.decode("utf-8", "surrogateescape").split("\0"):
        path = root / name
        if not name or path.suffix.lower() in SKIP_SUFFIXES or not path.is_file():
            continue  # a deleted but still tracked file is not there to read
        with path.open("rb") as f:
            if b"\0" in f.read(8192):
                continue
        files.append(path)
    return files


def _in_git_checkout(root: Path) -> bool:
    if shutil.which("git") is None:
        return False
    probe = subprocess.run(["git", "-C", str(root), "rev-parse", "--is-inside-work-tree"], capture_output=True)
    return probe.returncode == 0 and probe.stdout.strip() == b"true"


# Examples of each kind, assembled at run time (this file must stay clean).
_CAUGHT = (
    f"# The halftone shell ({_TICKET} 13, tenth {_PERIOD}), for soft lights",
    f"goals ({_TICKET}s 2 and 6): compute no longer than writing",
    f"see {_TICKET} #5",
    f"[below](#eevee-the-default-method-{_TICKET}-13-second-{_PERIOD})",
    f"since the sixth {_PERIOD} the helpers render only in EEVEE",
    f"measured in this {_PERIOD}",
    f"across {_PERIOD}s",
    f"# {_ATTEMPT.capitalize()}: F = 10 for the torch",
    f"periodic sides were {_ATTEMPT}",
)
_CLEAN = (
    f'@pytest.fixture(scope="{_PERIOD}")',
    f"@pytest.fixture(scope='{_PERIOD}')",
    f'_NOT_RENDER = re.compile(r"SVMCompiler|ShaderGraph|Scene|{_PERIOD.capitalize()}|Device|Manager")',
    f'if k in ("rna_type", "{_PERIOD}_uid", "is_evaluated"):',
    "the tiss" + "ue 13 cm away; a retry is not a narrative",  # in pieces, so no grep of this file trips on it
    "an issue the user can act on",
)


@pytest.mark.parametrize("line", _CAUGHT)
def test_each_kind_of_history_is_caught(line):
    assert offences(line), f"not caught: {line!r}"


@pytest.mark.parametrize("line", _CLEAN)
def test_the_legitimate_uses_pass(line):
    assert offences(line) == [], f"flagged although legitimate: {line!r}"


def test_no_tracked_text_file_cites_its_history():
    if not _in_git_checkout(ROOT):
        pytest.skip(f"{ROOT} is not a git checkout (no `git ls-files` to list the tracked files)")
    files = tracked_text_files(ROOT)
    assert len(files) >= 20, f"only {len(files)} tracked text files found; the listing is broken"
    found = []
    for path in files:
        text = path.read_text(encoding="utf-8", errors="replace")
        for number, line in enumerate(text.splitlines(), 1):
            kinds = offences(line)
            if kinds:
                found.append(f"{path.relative_to(ROOT).as_posix()}:{number}: {', '.join(kinds)}: "
                             f"{line.strip()[:120]}")
    if found:  # pytest.fail, not assert: the list itself is the message, not repeated in an assert's repr
        pytest.fail(f"{len(found)} line(s) cite the project's history (say what is and why; the story goes in the "
                    f"commit message):\n" + "\n".join(found), pytrace=False)
