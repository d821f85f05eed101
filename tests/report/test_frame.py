"""Reading run directories into the tidy frame: values, schema checks, clear errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from vheval.errors import ConfigError, DataError
from vheval.report.frame import COLUMNS, iter_records, load_frame, read_scores, resolve_source


def _scores(rows: list[dict[str, object]], **config: object) -> dict[str, object]:
    cfg = {"name": "r", "sum": "oracle", "apm": "retrieval", "objective": "il",
           "regime": "fine-tuned", **config}
    return {"schema_version": 1, "config": cfg, "cider_scope": "per-env", "rows": rows}


ROW = {"env": "env1", "seed": 0, "split": "all", "target": "program", "metric": "Bleu_1",
       "value": 0.25, "n": 4}


def test_columns_and_values(make_run) -> None:
    run = make_run("a", seeds=(0, 1))
    frame = load_frame([run])
    assert tuple(frame.columns) == COLUMNS
    assert set(frame["seed"]) == {0, 1}
    scores = json.loads((run / "scores.json").read_text())
    first = scores["rows"][0]
    got = frame[(frame["env"] == first["env"]) & (frame["seed"] == first["seed"])
                & (frame["split"] == first["split"]) & (frame["target"] == first["target"])
                & (frame["metric"] == first["metric"])]
    assert got["value"].item() == first["value"]
    assert frame.attrs["cider_scope"] == "per-env"


def test_null_value_is_nan_not_zero(make_run) -> None:
    frame = load_frame([make_run("a")])
    spice = frame[frame["metric"] == "SPICE"]["value"]
    assert len(spice) and spice.isna().all()


def test_scores_json_path_accepted(make_run) -> None:
    run = make_run("a")
    assert len(load_frame([run / "scores.json"])) == len(load_frame([run]))
    assert resolve_source(run / "scores.json").records is None
    assert resolve_source(run).records == run / "records.jsonl"


def test_wrong_schema_version_names_file(tmp_path: Path) -> None:
    path = tmp_path / "scores.json"
    doc = _scores([ROW])
    doc["schema_version"] = 2
    path.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=r"scores\.json.*schema_version 1, got 2") as info:
        read_scores(path)
    assert info.value.path == str(path)


def test_invalid_json_names_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "scores.json"
    path.write_text('{"schema_version": 1,\n "rows": [}')
    with pytest.raises(DataError) as info:
        read_scores(path)
    assert info.value.path == str(path) and info.value.line == 2


@pytest.mark.parametrize(("row", "message"), [
    ({**ROW, "value": "0.3"}, r"rows\[0\]\.value"),
    ({**ROW, "value": math.inf}, r"rows\[0\]\.value"),
    ({**ROW, "seed": "0"}, r"rows\[0\]\.seed"),
    ({k: v for k, v in ROW.items() if k != "metric"}, r"rows\[0\]: missing key\(s\) metric"),
    ({**ROW, "env": ""}, r"rows\[0\]\.env"),
])
def test_malformed_rows(tmp_path: Path, row: dict[str, object], message: str) -> None:
    path = tmp_path / "scores.json"
    path.write_text(json.dumps(_scores([row])))
    with pytest.raises(DataError, match=message):
        read_scores(path)


def test_missing_config_field(tmp_path: Path) -> None:
    path = tmp_path / "scores.json"
    doc = _scores([ROW])
    del doc["config"]["sum"]  # type: ignore[attr-defined]
    path.write_text(json.dumps(doc))
    with pytest.raises(DataError, match=r"config\.sum"):
        read_scores(path)


def test_duplicate_cells_across_files(tmp_path: Path) -> None:
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "scores.json").write_text(json.dumps(_scores([ROW])))
    with pytest.raises(DataError, match=r"more than once in: .*a, .*b"):
        load_frame([tmp_path / "a", tmp_path / "b"])


def test_bad_paths_are_usage_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError):
        load_frame([])
    with pytest.raises(ConfigError, match="no such"):
        load_frame([tmp_path / "missing"])
    with pytest.raises(ConfigError, match="scores.json"):
        load_frame([tmp_path])


def test_records_schema_checked_per_line(tmp_path: Path) -> None:
    path = tmp_path / "records.jsonl"
    good = {"schema_version": 1, "episode_id": "e", "env_id": "env1", "seed": 0}
    path.write_text(json.dumps(good) + "\n" + json.dumps({**good, "schema_version": 0}) + "\n")
    it = iter_records(path)
    assert next(it)["episode_id"] == "e"
    with pytest.raises(DataError) as info:
        next(it)
    assert info.value.line == 2 and "records.jsonl:2" in str(info.value)


def test_record_field_types_checked(tmp_path: Path) -> None:
    path = tmp_path / "records.jsonl"
    path.write_text(json.dumps({"schema_version": 1, "episode_id": "e", "env_id": "env1",
                                "seed": "zero"}) + "\n")
    with pytest.raises(DataError, match="seed must be an integer") as info:
        list(iter_records(path))
    assert info.value.line == 1
