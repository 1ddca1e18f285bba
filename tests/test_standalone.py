"""The repository stands alone: no tracked file reads or names anything outside it.

A user's clone has no team folder beside it, so a test, a benchmark or a document that points
at that folder, an absolute machine path or the team's private reference notes breaks (or
misleads) there.  Nor do the sources cite the team's issue numbers: they say what was meant.
CI also runs the whole suite from a copy of the clone in an empty temporary folder (``.ci/run``).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SELF = "tests/test_standalone.py"  # the one file that spells the patterns (left out of the scan)

#: Paths that leave the repository, and the private notes of the team that wrote it.  Each
#: pattern is assembled from pieces so that this file does not match itself.
_SHARED = "sha" + "red"
LEAVING = re.compile(
    "|".join([
        r"\.\./" + _SHARED,                                     # the team folder beside the clone
        r"/wo" + r"rk/",                                        # the team machine's absolute paths
        r"(?<![\w.-])" + _SHARED + r"/(?:acceptance|reference)",  # its acceptance and reference folders
        r"[\"']" + _SHARED + r"[\"']\s*[/,)]",                  # Path(...) / "shared" / ...
        r"\b(?:simulation|data-formats|circuits|identification|real-pilots|digital-export|xplane)"
        + r"\.md\b",                                             # the team's reference notes
        r"\bARCHITECTURE" + r"\.md\b",                          # the old design guide (now docs/)
    ])
)
#: The team's issue tracker is not the user's: "issue 3", "issues 4/5", "issue #7".
ISSUE = re.compile(r"\bissues? ?#?\d+", re.IGNORECASE)
#: References to issue numbers of other projects' public trackers are fine (they can be looked up).
_PUBLIC_ISSUE = re.compile(r"(?:github\.com/\S+/issues/\d+|its issue #\d+|\w+ issue #\d+)", re.IGNORECASE)

_SKIP_SUFFIXES = {".png", ".jpg", ".jpeg", ".gif", ".svg", ".ico", ".mat", ".pdf", ".whl", ".gz", ".zip"}


def _tracked_files() -> list[Path]:
    """Files git tracks (or, outside a git checkout such as an sdist, every file under the root)."""
    try:
        out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True,
                             timeout=60).stdout.decode()
        names = [n for n in out.split("\0") if n]
    except (OSError, subprocess.SubprocessError):
        names = []
    if names:
        return [ROOT / n for n in names if n != SELF]
    skip = {".git", ".venv", "__pycache__", ".mypy_cache", ".ruff_cache", "_build", "build", "dist", "out"}
    return [p for p in ROOT.rglob("*") if p.is_file() and not skip & set(p.relative_to(ROOT).parts)
            and p.relative_to(ROOT).as_posix() != SELF]


def _offending(pattern: re.Pattern[str], allow: re.Pattern[str] | None = None) -> list[str]:
    hits = []
    for path in _tracked_files():
        if path.suffix.lower() in _SKIP_SUFFIXES or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if pattern.search(allow.sub("", line) if allow is not None else line):
                hits.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:160]}")
    return hits


def test_tree_is_listed() -> None:
    files = {p.relative_to(ROOT).as_posix() for p in _tracked_files()}
    assert {"pyproject.toml", "Makefile", "src/pilotmodel/__init__.py"} <= files and SELF not in files


def test_no_path_leaves_the_repository() -> None:
    hits = _offending(LEAVING)
    assert not hits, "files name paths outside the repository:\n" + "\n".join(hits)


def test_no_team_issue_numbers() -> None:
    hits = _offending(ISSUE, _PUBLIC_ISSUE)
    assert not hits, "files cite issue numbers (say what was meant instead):\n" + "\n".join(hits)


@pytest.mark.parametrize(
    ("line", "leaves"),
    [
        ('ACCEPTANCE = ROOT.parent / "' + _SHARED + '" / "acceptance"', True),
        ("see ../" + _SHARED + "/acceptance/run identify", True),
        ("open('/wo" + "rk/main/x')", True),
        ("see data-formats" + ".md §4.2", True),
        ("the project's ARCHITECTURE" + ".md", True),
        ("outputs from one " + _SHARED + " pair of integrators", False),
        ("docs/architecture.md", False),
        ('Figure(name="../x")', False),
    ],
)
def test_the_pattern_catches_what_it_should(line: str, leaves: bool) -> None:
    assert bool(LEAVING.search(line)) is leaves


@pytest.mark.parametrize(
    ("line", "flagged"),
    [
        ("Target (issue 5): a 120 s trial", True),
        ("Issues 4/5 said so", True),
        ("python-control has no transport delay (its issue #628 is open)", False),
        ("every warning that pilotmodel issues.", False),
    ],
)
def test_the_issue_pattern(line: str, flagged: bool) -> None:
    allowed = _PUBLIC_ISSUE.sub("", line)
    assert bool(ISSUE.search(allowed)) is flagged
