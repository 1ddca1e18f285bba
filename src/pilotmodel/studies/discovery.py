"""Find the recordings of a study and tell whose trial each one is.

A study is a set of recording files.  Each file belongs to a pilot and, optionally, a session and a
trial.  These identifiers come either from a *manifest* (a CSV file with a ``file`` column and
``pilot``, ``session``, ``trial`` columns) or from a *file-name pattern* such as
``{pilot}_trial{trial}``, matched against each file's name without its extension (or, when the
pattern holds a ``/``, against its path below the searched folder).
"""

from __future__ import annotations

import csv
import glob
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..errors import FileFormatError, ParameterError

__all__ = [
    "DEFAULT_PATTERNS",
    "RECORDING_EXTENSIONS",
    "FilePattern",
    "StudyItem",
    "discover",
    "find_files",
    "read_manifest",
]

#: File extensions the recording readers know (CSV/TSV, X-Plane ``Data.txt``, MATLAB ``.mat``).
RECORDING_EXTENSIONS: tuple[str, ...] = (".csv", ".tsv", ".txt", ".mat")

#: Patterns tried in turn when the user gives none; a file matching none gets its stem as pilot.
DEFAULT_PATTERNS: tuple[str, ...] = (
    "{pilot}_session{session}_trial{trial}",
    "{pilot}_s{session}_trial{trial}",
    "{pilot}_trial{trial}",
)

_FIELDS = ("pilot", "session", "trial")
_FIELD_RE = re.compile(r"\{([^{}]*)\}")


@dataclass(frozen=True, kw_only=True, slots=True)
class StudyItem:
    """One recording of a study, with whose trial it is.

    Attributes
    ----------
    file : str
        Absolute path of the recording.
    pilot, session, trial : str
        Identifiers ("" when unknown).
    problem : str
        Why this file cannot be processed ("" when it can), e.g. its name does not match the
        pattern given; the batch turns it into an error row.
    note : str
        How the identifiers were found (e.g. "no pattern matched: pilot taken from the file name").

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "p01_trial03.csv").write_text("time,input,output\\n0,0,0\\n")
    >>> item = discover(d, pattern="p{pilot}_trial{trial}")[0]
    >>> item.pilot, item.trial, item.problem
    ('01', '03', '')
    """

    file: str
    pilot: str = ""
    session: str = ""
    trial: str = ""
    problem: str = ""
    note: str = ""


@dataclass(frozen=True, kw_only=True, slots=True)
class FilePattern:
    """A file-name pattern with ``{pilot}``, ``{session}``, ``{trial}`` fields and ``{}`` wildcards.

    Literal text matches itself; ``*`` matches any run of characters.  A field matches one or more
    characters (never ``/``), the shortest that lets the whole name match.

    Examples
    --------
    >>> FilePattern.parse("{pilot}_trial{trial}").match("p01_trial03")
    {'pilot': 'p01', 'trial': '03'}
    >>> FilePattern.parse("{pilot}_trial{trial}").match("calibration") is None
    True
    """

    text: str
    regex: str
    uses_path: bool

    @classmethod
    def parse(cls, text: str) -> FilePattern:
        """Compile ``text``; raise ParameterError on an unknown or repeated field."""
        if not text or not text.strip():
            raise ParameterError("--pattern must not be empty")
        parts: list[str] = []
        seen: set[str] = set()
        pos = 0
        for m in _FIELD_RE.finditer(text):
            parts.append(_literal(text[pos:m.start()]))
            name = m.group(1).strip()
            if name == "":
                parts.append(r"[^/]+?")
            elif name in _FIELDS:
                if name in seen:
                    raise ParameterError(f"--pattern {text!r}: field {{{name}}} appears twice")
                seen.add(name)
                parts.append(rf"(?P<{name}>[^/]+?)")
            else:
                raise ParameterError(
                    f"--pattern {text!r}: unknown field {{{name}}}; the fields are "
                    "{pilot}, {session}, {trial} and {} (anything)"
                )
            pos = m.end()
        parts.append(_literal(text[pos:]))
        if "{" in text[pos:] or "}" in text[pos:]:
            raise ParameterError(f"--pattern {text!r}: unbalanced brace")
        if "pilot" not in seen:
            raise ParameterError(f"--pattern {text!r} must contain the field {{pilot}}")
        return cls(text=text, regex="".join(parts), uses_path="/" in text)

    def match(self, name: str) -> dict[str, str] | None:
        """Return the fields found in ``name`` (no extension), or None when it does not match."""
        m = re.fullmatch(self.regex, name)
        if m is None:
            return None
        return {k: v for k, v in m.groupdict().items() if v is not None}


def _literal(text: str) -> str:
    if "{" in text or "}" in text:
        raise ParameterError(f"--pattern: unbalanced brace in {text!r}")
    return ".*?".join(re.escape(piece) for piece in text.split("*"))


def find_files(source: str | os.PathLike[str], *, extensions: Sequence[str] = RECORDING_EXTENSIONS,
               exclude: Iterable[str | os.PathLike[str]] = ()) -> tuple[Path, ...]:
    """Return the recording files in a folder (searched recursively) or matched by a glob.

    Hidden files and folders (name starting with ``.``) are skipped, and so are the paths in
    ``exclude`` (the batch's own results files).  The result is sorted and free of duplicates.

    Parameters
    ----------
    source : str or path
        A folder, a single file, or a glob pattern (``**`` recurses).
    extensions : sequence of str
        File extensions to keep (case-insensitive) when searching a folder or a glob.
    exclude : iterable of paths
        Files never to return.

    Raises
    ------
    FileFormatError
        When ``source`` names nothing or no recording is found.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> for name in ("a.csv", "sub/b.csv", ".hidden.csv", "notes.json"):
    ...     (d / name).parent.mkdir(exist_ok=True)
    ...     _ = (d / name).write_text("time,input,output\\n")
    >>> [p.relative_to(d).as_posix() for p in find_files(d)]
    ['a.csv', 'sub/b.csv']
    """
    src = str(source)
    skip = {os.path.abspath(p) for p in exclude}
    exts = tuple(e.lower() for e in extensions)
    found: list[Path] = []
    p = Path(src)
    if p.is_dir():
        for root, dirs, files in os.walk(p):
            dirs[:] = sorted(d for d in dirs if not d.startswith("."))
            for f in files:
                if not f.startswith(".") and f.lower().endswith(exts):
                    found.append(Path(root) / f)
    elif p.is_file():
        found.append(p)
    elif glob.has_magic(src):
        for g in glob.glob(src, recursive=True):
            q = Path(g)
            if q.is_file() and not q.name.startswith(".") and q.name.lower().endswith(exts):
                found.append(q)
    else:
        raise FileFormatError(f"{src}: no such folder or file, and not a glob pattern")
    out = sorted({Path(os.path.abspath(f)) for f in found if os.path.abspath(f) not in skip})
    if not out:
        raise FileFormatError(
            f"{src}: no recording found (looked for {', '.join(exts)}; hidden files skipped)"
        )
    return tuple(out)


def _root_of(source: str) -> Path:
    p = Path(source)
    if p.is_dir():
        return Path(os.path.abspath(p))
    if p.is_file():
        return Path(os.path.abspath(p.parent))
    head = source.split("*")[0].split("?")[0].split("[")[0]
    return Path(os.path.abspath(os.path.dirname(head) or "."))


def _identify(path: Path, root: Path, patterns: Sequence[FilePattern], explicit: bool) -> StudyItem:
    rel = os.path.relpath(path, root).replace(os.sep, "/")
    rel_noext = rel[: -len(path.suffix)] if path.suffix else rel
    for pat in patterns:
        fields = pat.match(rel_noext if pat.uses_path else path.stem)
        if fields is not None:
            return StudyItem(file=str(path), **fields)
    if explicit:
        return StudyItem(
            file=str(path), pilot=path.stem,
            problem=f"file name {(rel_noext if patterns[0].uses_path else path.stem)!r} does not match "
                    f"--pattern {patterns[0].text!r}",
        )
    return StudyItem(file=str(path), pilot=path.stem,
                     note="no file-name pattern matched: pilot taken from the file name")


def read_manifest(path: str | os.PathLike[str]) -> tuple[StudyItem, ...]:
    """Read a manifest CSV: a ``file`` column and optional ``pilot``, ``session``, ``trial``.

    Relative file paths are taken from the manifest's folder.  Column names are matched without
    regard to case or surrounding blanks.  A listed file that does not exist becomes an item with a
    ``problem`` (an error row in the batch), not an exception.

    Raises
    ------
    FileFormatError
        When the manifest is missing, empty, has no ``file`` column, a row with a blank file, or
        lists a file twice; the message names the manifest and line.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> _ = (d / "m.csv").write_text("file,pilot,trial\\nrun1.csv,anna,1\\n")
    >>> item, = read_manifest(d / "m.csv")
    >>> item.pilot, item.trial, item.problem.endswith("not found")
    ('anna', '1', True)
    """
    mpath = Path(path)
    try:
        text = mpath.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise FileFormatError(f"{mpath}: manifest not found") from None
    except UnicodeDecodeError:
        raise FileFormatError(f"{mpath}: manifest is not a UTF-8 text (CSV) file") from None
    rows = list(csv.reader(text.splitlines()))
    if not rows or not any(cell.strip() for cell in rows[0]):
        raise FileFormatError(f"{mpath}: manifest is empty (want a header with a 'file' column)")
    header = [c.strip().lower() for c in rows[0]]
    if "file" not in header:
        raise FileFormatError(f"{mpath} line 1: manifest has no 'file' column (columns: {rows[0]})")
    idx = {name: header.index(name) for name in ("file", *_FIELDS) if name in header}
    base = Path(os.path.abspath(mpath.parent))
    items: list[StudyItem] = []
    seen: dict[str, int] = {}
    for lineno, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise FileFormatError(
                f"{mpath} line {lineno}: {len(row)} cells, the header has {len(header)}"
            )
        name = row[idx["file"]].strip()
        if not name:
            raise FileFormatError(f"{mpath} line {lineno}: the 'file' cell is blank")
        fpath = Path(name) if os.path.isabs(name) else base / name
        key = os.path.abspath(fpath)
        if key in seen:
            raise FileFormatError(
                f"{mpath} line {lineno}: file {name!r} is already listed on line {seen[key]}"
            )
        seen[key] = lineno
        fields = {f: row[idx[f]].strip() for f in _FIELDS if f in idx}
        problem = "" if os.path.isfile(key) else f"{name}: listed in {mpath.name} but not found"
        if not fields.get("pilot"):
            fields["pilot"] = fpath.stem
        items.append(StudyItem(file=key, problem=problem, **fields))
    if not items:
        raise FileFormatError(f"{mpath}: manifest lists no file")
    return tuple(items)


def discover(source: str | os.PathLike[str] | None, *, pattern: str | None = None,
             manifest: str | os.PathLike[str] | None = None,
             exclude: Iterable[str | os.PathLike[str]] = ()) -> tuple[StudyItem, ...]:
    """Return the study's items: the files found and whose trial each one is.

    Parameters
    ----------
    source : str, path or None
        A folder (searched recursively), a file or a glob.  May be None when ``manifest`` is given:
        the manifest then lists the files.
    pattern : str, optional
        File-name pattern such as ``"{pilot}_trial{trial}"`` or ``"{pilot}/{session}/run{trial}"``.
        When given, a file that does not match becomes an item with a ``problem``.  When not given,
        :data:`DEFAULT_PATTERNS` are tried in turn and a file matching none takes its name as the
        pilot.
    manifest : path, optional
        Manifest CSV (see :func:`read_manifest`).  With ``source`` too, the files found in
        ``source`` take their identifiers from the manifest (matched by path, then by name) and a
        file the manifest does not list becomes an item with a ``problem``.
    exclude : iterable of paths
        Files never to treat as recordings (the results files).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> for n in ("p01_trial01.csv", "p01_trial02.csv", "p02_trial01.csv"):
    ...     _ = (d / n).write_text("time,input,output\\n")
    >>> [(i.pilot, i.trial) for i in discover(d)]
    [('p01', '01'), ('p01', '02'), ('p02', '01')]
    """
    if pattern is not None and manifest is not None:
        raise ParameterError("give either --pattern or --manifest, not both")
    if manifest is not None:
        listed = read_manifest(manifest)
        if source is None:
            return listed
        by_path = {i.file: i for i in listed}
        by_name: dict[str, list[StudyItem]] = {}
        for i in listed:
            by_name.setdefault(os.path.basename(i.file), []).append(i)
        items = []
        for f in find_files(source, exclude=exclude):
            hit = by_path.get(str(f))
            if hit is None and len(by_name.get(f.name, [])) == 1:
                hit = by_name[f.name][0]
            if hit is None:
                items.append(StudyItem(file=str(f), pilot=f.stem,
                                       problem=f"{f.name}: not listed in manifest {Path(manifest).name}"))
            else:
                items.append(StudyItem(file=str(f), pilot=hit.pilot, session=hit.session,
                                       trial=hit.trial))
        return tuple(items)
    if source is None:
        raise ParameterError("give a folder, file or glob of recordings, or --manifest")
    pats = (FilePattern.parse(pattern),) if pattern is not None else tuple(
        FilePattern.parse(p) for p in DEFAULT_PATTERNS)
    root = _root_of(str(source))
    return tuple(_identify(f, root, pats, pattern is not None)
                 for f in find_files(source, exclude=exclude))
