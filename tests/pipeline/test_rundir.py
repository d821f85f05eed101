"""Run directory: fsync'd appends, torn-tail repair, identity guard, single writer."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.errors import ConfigError, DataError
from vheval.pipeline.rundir import RunDir, read_records


def _rec(i: int, seed: int = 0) -> dict[str, object]:
    return {"schema_version": 1, "episode_id": f"ep{i}", "env_id": "env1", "seed": seed, "summary": "ünï"}


def test_append_and_read_back(tmp_path: Path) -> None:
    with RunDir(tmp_path / "r", "h1") as rd:
        rd.write_manifest({"config_hash": "h1"})
        for i in range(3):
            rd.append(_rec(i))
        rd.append(_rec(0, seed=1))
    with RunDir(tmp_path / "r", "h1") as rd:
        done = rd.finished()
    assert sorted(done) == [("ep0", 0), ("ep0", 1), ("ep1", 0), ("ep2", 0)]


def test_torn_last_line_is_cut_and_appending_continues(tmp_path: Path) -> None:
    with RunDir(tmp_path / "r", "h") as rd:
        rd.write_manifest({"config_hash": "h"})
        rd.append(_rec(0))
        rd.append(_rec(1))
    path = tmp_path / "r" / "records.jsonl"
    with open(path, "ab") as fh:
        fh.write(b'{"schema_version": 1, "episode_id": "ep2", "se')  # killed mid-write
    with RunDir(tmp_path / "r", "h") as rd:
        assert sorted(rd.finished()) == [("ep0", 0), ("ep1", 0)]
        rd.append(_rec(2))
    lines = path.read_text().splitlines()
    assert [json.loads(x)["episode_id"] for x in lines] == ["ep0", "ep1", "ep2"]


def test_corrupt_middle_line_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "records.jsonl"
    path.write_text('{"episode_id": "a", "seed": 0}\nnot json\n{"episode_id": "b", "seed": 0}\n')
    with pytest.raises(DataError) as info:
        read_records(path)
    assert info.value.line == 2
    path.write_text('{"episode_id": "a", "seed": 0}\n{"episode_id": "b", "se\n')
    assert [r["episode_id"] for r in read_records(path)] == ["a"]  # corrupt last line dropped


def test_other_settings_are_refused(tmp_path: Path) -> None:
    with RunDir(tmp_path / "r", "h1") as rd:
        rd.write_manifest({"config_hash": "h1"})
    with pytest.raises(ConfigError, match="different settings"):
        RunDir(tmp_path / "r", "h2")


def test_one_writer_per_directory(tmp_path: Path) -> None:
    with RunDir(tmp_path / "r", "h"), pytest.raises(ConfigError, match="another vheval run"):
        RunDir(tmp_path / "r", "h")
    RunDir(tmp_path / "r", "h").close()  # released


def _tree(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*"))
            if p.is_file()}


@pytest.mark.parametrize(("name", "content"), [
    ("scores.json", '{"mine": "a user\'s scores"}'),
    ("records.jsonl", '{"my": "records"}\n'),
    ("observations/mine.png", "not vheval's"),
    ("manifest.json", '{"title": "my own manifest"}'),
    ("manifest.json", "[1, 2, 3]"),
])
def test_a_users_files_are_never_overwritten(tmp_path: Path, name: str, content: str) -> None:
    """A directory without a vheval manifest that holds a file a run writes is refused before
    anything is created in it (not even the lock file)."""
    target = tmp_path / "mine"
    (target / name).parent.mkdir(parents=True, exist_ok=True)
    (target / name).write_text(content)
    before = _tree(target)
    with pytest.raises(ConfigError, match="manifest") as exc:
        RunDir(target, "h")
    assert exc.value.hint and "--output" in exc.value.hint
    assert _tree(target) == before and not (target / ".lock").exists()


def test_a_folder_with_unrelated_files_is_fine(tmp_path: Path) -> None:
    target = tmp_path / "mine"
    target.mkdir()
    (target / "notes.txt").write_text("kept")
    (target / "records.jsonl").write_text("")  # empty: nothing to lose
    with RunDir(target, "h") as rd:
        rd.write_manifest({"config_hash": "h"})
        rd.append(_rec(0))
    assert (target / "notes.txt").read_text() == "kept"


def test_an_output_that_is_a_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "file"
    path.write_text("x")
    with pytest.raises(ConfigError, match="is a file"):
        RunDir(path, "h")
