"""Discovery: folders, globs, hidden and excluded files, file-name patterns, manifests."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pilotmodel.errors import FileFormatError, ParameterError
from pilotmodel.studies.discovery import FilePattern, discover, find_files, read_manifest


def _touch(root: Path, *names: str) -> None:
    for n in names:
        p = root / n
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text("time,input,output\n")


def test_folder_is_searched_recursively_skipping_hidden_and_excluded(tmp_path: Path) -> None:
    _touch(tmp_path, "a.csv", "sub/b.txt", "sub/c.mat", ".hidden.csv", ".cache/d.csv", "notes.json",
           "results.csv")
    found = find_files(tmp_path, exclude=[tmp_path / "results.csv"])
    assert [p.relative_to(tmp_path).as_posix() for p in found] == ["a.csv", "sub/b.txt", "sub/c.mat"]
    assert all(p.is_absolute() for p in found)


def test_glob_and_single_file(tmp_path: Path) -> None:
    _touch(tmp_path, "x/p1_trial1.csv", "x/p1_trial2.csv", "y/p2_trial1.csv")
    assert len(find_files(str(tmp_path / "**" / "*trial1.csv"))) == 2
    assert len(find_files(tmp_path / "x" / "p1_trial2.csv")) == 1


def test_nothing_found_is_an_error_naming_the_source(tmp_path: Path) -> None:
    with pytest.raises(FileFormatError, match="no recording found"):
        find_files(tmp_path)
    with pytest.raises(FileFormatError, match="no such folder"):
        find_files(tmp_path / "missing")


def test_default_patterns_and_fallback(tmp_path: Path) -> None:
    _touch(tmp_path, "p01_trial03.csv", "anna_session2_trial1.csv", "bob_s1_trial4.csv", "calibration.csv")
    items = {Path(i.file).name: i for i in discover(tmp_path)}
    assert (items["p01_trial03.csv"].pilot, items["p01_trial03.csv"].trial) == ("p01", "03")
    a = items["anna_session2_trial1.csv"]
    assert (a.pilot, a.session, a.trial) == ("anna", "2", "1")
    b = items["bob_s1_trial4.csv"]
    assert (b.pilot, b.session, b.trial) == ("bob", "1", "4")
    c = items["calibration.csv"]
    assert c.pilot == "calibration" and not c.problem and "no file-name pattern matched" in c.note


def test_explicit_pattern_non_match_is_a_problem_not_an_exception(tmp_path: Path) -> None:
    _touch(tmp_path, "p01-run3.csv", "other.csv")
    items = {Path(i.file).name: i for i in discover(tmp_path, pattern="{pilot}-run{trial}")}
    assert (items["p01-run3.csv"].pilot, items["p01-run3.csv"].trial) == ("p01", "3")
    assert "does not match --pattern" in items["other.csv"].problem


def test_path_pattern_uses_folders(tmp_path: Path) -> None:
    _touch(tmp_path, "anna/s2/run5.csv")
    (item,) = discover(tmp_path, pattern="{pilot}/s{session}/run{trial}")
    assert (item.pilot, item.session, item.trial) == ("anna", "2", "5")


def test_wildcards_in_patterns() -> None:
    pat = FilePattern.parse("{pilot}_{}_t{trial}")
    assert pat.match("p7_2026-01-03_t2") == {"pilot": "p7", "trial": "2"}
    got = FilePattern.parse("*_{pilot}_trial{trial}").match("lab3_p9_trial1")
    assert got == {"pilot": "p9", "trial": "1"}


@pytest.mark.parametrize("bad, why", [
    ("{pilot}_{trail}", "unknown field"),
    ("{trial}", "must contain the field {pilot}"),
    ("{pilot}_{pilot}", "appears twice"),
    ("{pilot}_trial{trial", "brace"),
    ("", "must not be empty"),
])
def test_bad_patterns(bad: str, why: str) -> None:
    with pytest.raises(ParameterError, match=why):
        FilePattern.parse(bad)


@settings(max_examples=100, deadline=None)
@given(pilot=st.text("abcXYZ019-", min_size=1, max_size=8), trial=st.integers(0, 999))
def test_pattern_round_trip(pilot: str, trial: int) -> None:
    assert FilePattern.parse("{pilot}_trial{trial}").match(f"{pilot}_trial{trial}") == {
        "pilot": pilot, "trial": str(trial)}


def test_manifest(tmp_path: Path) -> None:
    _touch(tmp_path, "data/r1.csv", "data/r2.csv")
    m = tmp_path / "data" / "manifest.csv"
    m.write_text("File , Pilot,session,trial\nr1.csv,anna,1,1\nr2.csv,anna,1,2\n\nmissing.csv,bob,1,1\n")
    items = read_manifest(m)
    assert [(i.pilot, i.session, i.trial) for i in items] == [("anna", "1", "1"), ("anna", "1", "2"),
                                                              ("bob", "1", "1")]
    assert items[0].file == str(tmp_path / "data" / "r1.csv")
    assert items[2].problem.endswith("not found")
    # with a folder too: files the manifest does not list become problems
    _touch(tmp_path, "data/r3.csv")
    found = {Path(i.file).name: i for i in discover(tmp_path / "data", manifest=m)}
    assert found["r2.csv"].trial == "2" and "not listed in manifest" in found["r3.csv"].problem


@pytest.mark.parametrize("text, why", [
    ("", "empty"),
    ("path,pilot\na.csv,x\n", "no 'file' column"),
    ("file,pilot\na.csv,x\na.csv,y\n", "line 3: file 'a.csv' is already listed on line 2"),
    ("file,pilot\n,x\n", "line 2: the 'file' cell is blank"),
    ("file,pilot\na.csv\n", "line 2: 1 cells"),
])
def test_bad_manifests(tmp_path: Path, text: str, why: str) -> None:
    m = tmp_path / "m.csv"
    m.write_text(text)
    with pytest.raises(FileFormatError, match=why):
        read_manifest(m)


def test_pattern_and_manifest_exclude_each_other(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="not both"):
        discover(tmp_path, pattern="{pilot}", manifest=tmp_path / "m.csv")
