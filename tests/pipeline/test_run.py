"""End to end on the embedded demo: the default job, cache hits, resume after SIGKILL, errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from vheval.errors import ConfigError
from vheval.pipeline import RunConfig, read_records, run

#: every run scores text through pycocoevalcap's PTB tokenizer (Java)
pytestmark = pytest.mark.java

HERE = Path(__file__).resolve().parent
FAST = ("Bleu_1", "Bleu_4", "ROUGE_L", "CIDEr")  # no METEOR JVM: keeps the area's tests quick


def _cfg(**settings: Any) -> RunConfig:
    """A run of the cheap baselines (oracle SUM, retrieval APM) unless a test names others."""
    settings.setdefault("sum", "oracle")
    settings.setdefault("apm", "retrieval")
    return RunConfig(**settings)


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    cache = tmp_path / "cache"
    monkeypatch.setenv("VHEVAL_CACHE", str(cache))
    return cache


def _demo_size(**settings: Any) -> int:
    """Episodes a run with ``settings`` evaluates (held-out episodes by default)."""
    from vheval.pipeline.selection import select

    return len(select(RunConfig.from_mapping(settings)).episodes)


def _all_demo() -> tuple[Any, ...]:
    from vheval.data import load_benchmark

    return load_benchmark("demo").episodes


def _record_key(rec: dict[str, Any]) -> tuple[str, int]:
    return (rec["episode_id"], rec["seed"])


@pytest.mark.models
def test_default_job_on_the_demo(tmp_path: Path) -> None:
    """`vheval run` defaults: demo, the bundled BLIP + REINFORCE BART, all envs, open loop,
    all metrics."""
    cfg = RunConfig(output=tmp_path / "run", progress=False)
    result = run(cfg)
    n = _demo_size()
    assert result.n_records == result.n_new == n
    records = read_records(result.run_dir / "records.jsonl")
    assert len(records) == n and len({_record_key(r) for r in records}) == n
    for rec in records:
        assert rec["schema_version"] == 1 and rec["mode"] == "open"
        assert rec["summary"] and rec["reference_summary"]
        assert rec["reference_source"] == "authored"  # the demo ships its own summaries
        assert rec["failure_stage"] in (None, "action", "execution")
        assert (rec["failure_stage"] is None) == rec["executable"]
        assert rec["observation"] is None or (result.run_dir / rec["observation"]).is_file()
    scores = json.loads((result.run_dir / "scores.json").read_text())
    assert scores["caption_references"] == ["authored"]
    manifest = json.loads((result.run_dir / "manifest.json").read_text())
    assert manifest["status"] == "complete" and manifest["config_hash"] == cfg.config_hash()
    assert manifest["benchmark"]["data_hash"].startswith("sha256:")
    assert manifest["models"]["sum"]["name"] == "blip"
    assert manifest["models"]["apm"]["args"]["checkpoint"] == "bundled:apm-bart-reinforce"
    # labels come from the bundled checkpoint's training card
    assert (scores["config"]["objective"], scores["config"]["regime"]) == (
        "reinforce", "trained from scratch")  # the bundled APM: tiny random init, then trained
    assert manifest["versions"]["pycocoevalcap"]
    envs = {r["env_id"] for r in records}
    rows = {(r["env"], r["split"], r["target"], r["metric"]): r for r in scores["rows"]}
    for env in [*envs, "all"]:
        for metric in ("Bleu_4", "METEOR", "ROUGE_L", "CIDEr"):
            assert rows[(env, "all", "program", metric)]["value"] is not None
        spice = rows[(env, "all", "caption", "SPICE")]["value"]  # null without CoreNLP
        assert spice is None or 0.0 <= spice <= 1.0
    # every record is held out from the retrieval index (the training split)
    assert not any(r["seen_in_training"] for r in records)
    assert manifest["benchmark"]["n_train"] + n <= len(_all_demo())
    execution = rows[("all", "all", "execution", "executable")]
    assert execution["n"] == n
    assert execution["value"] == pytest.approx(sum(r["executable"] for r in records) / n)


def test_gold_apm_is_fully_executable_in_both_modes(tmp_path: Path) -> None:
    for mode in ("open", "closed"):
        cfg = RunConfig.from_mapping({"apm": "gold", "mode": mode, "output": tmp_path / mode,
                                      "metrics": list(FAST), "progress": False})
        result = run(cfg)
        records = read_records(result.run_dir / "records.jsonl")
        assert all(r["executable"] for r in records), [
            (r["episode_id"], r["error"]) for r in records if not r["executable"]]
        rows = {(r["env"], r["split"], r["target"], r["metric"]): r["value"]
                for r in result.scores["rows"]}
        assert rows[("all", "all", "execution", "executable")] == 1.0
        assert rows[("all", "all", "program", "Bleu_1")] == pytest.approx(1.0)


def test_rerun_hits_the_cache_and_gives_identical_records(tmp_path: Path) -> None:
    base = {"metrics": list(FAST), "progress": False, "name": "same", "mode": "closed"}
    first = run(RunConfig.from_mapping({**base, "output": tmp_path / "a"}))
    second = run(RunConfig.from_mapping({**base, "output": tmp_path / "b"}))
    # (a cold run may already hit: two episodes can reach the same state)
    assert first.cache_misses > 0
    assert second.cache_misses == 0
    assert second.cache_hits == first.cache_hits + first.cache_misses
    assert read_records(first.run_dir / "records.jsonl") == read_records(
        second.run_dir / "records.jsonl")
    assert first.scores == second.scores
    # --no-cache neither reads nor writes
    third = run(RunConfig.from_mapping({**base, "output": tmp_path / "c", "cache": False}))
    assert third.cache_hits == 0 and third.scores == first.scores
    # rerunning into a finished directory resumes: nothing new to do
    again = run(RunConfig.from_mapping({**base, "output": tmp_path / "a"}))
    assert again.n_new == 0 and again.scores == first.scores


def _slow_cmd(out: Path, delay: float) -> list[str]:
    return [sys.executable, str(HERE / "slow_run.py"), "run", "--sum", "oracle",
            "--apm", f"slow={delay}",
            "--batch-size", "1", "--seeds", "0,1", "--output", str(out), "--name", "resume",
            "--metrics", ",".join(FAST), "--no-progress"]


def test_resume_after_sigkill_is_identical_to_an_uninterrupted_run(tmp_path: Path) -> None:
    sys.path.insert(0, str(HERE))
    try:
        from slow_run import register
    finally:
        sys.path.remove(str(HERE))
    register()
    n = 2 * _demo_size()
    env = {**os.environ, "VHEVAL_CACHE": str(tmp_path / "cache")}
    killed = tmp_path / "killed"
    proc = subprocess.Popen(_slow_cmd(killed, 0.05), env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    records = killed / "records.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if records.exists() and records.read_bytes().count(b"\n") >= 3:
            break
        time.sleep(0.01)
    assert proc.poll() is None, proc.communicate()[0].decode()[-2000:]
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = records.read_bytes().count(b"\n")
    assert 3 <= done < n, "the kill must land mid-run"
    with open(records, "ab") as fh:  # and a line torn by the kill
        fh.write(b'{"schema_version": 1, "episode_id": "tor')
    manifest = json.loads((killed / "manifest.json").read_text())
    assert manifest["status"] == "running"

    resumed = subprocess.run(_slow_cmd(killed, 0.05), env=env, capture_output=True, text=True,
                             timeout=300, check=False)
    assert resumed.returncode == 0, resumed.stdout[-2000:] + resumed.stderr[-2000:]
    # the uninterrupted reference, same settings
    ref = run(RunConfig.from_mapping({"sum": "oracle", "apm": "slow=0.05", "batch_size": 1,
                                      "seeds": "0,1",
                                      "output": tmp_path / "ref", "name": "resume",
                                      "metrics": list(FAST), "progress": False}))
    got = read_records(records)
    want = read_records(ref.run_dir / "records.jsonl")
    assert len(got) == n and len({_record_key(r) for r in got}) == n  # no duplicate, none lost
    assert sorted(got, key=_record_key) == sorted(want, key=_record_key)
    assert json.loads((killed / "scores.json").read_text()) == ref.scores
    sessions = json.loads((killed / "manifest.json").read_text())["sessions"]
    assert [s["status"] for s in sessions] == ["running", "complete"]
    assert sessions[1]["new_records"] == n - done


def test_config_errors_stop_before_any_work(tmp_path: Path) -> None:
    from vheval_cli.app import app

    runner = CliRunner()
    out = tmp_path / "never"
    no_weights = tmp_path / "no-weights"  # a checkpoint folder without weight files
    no_weights.mkdir()
    (no_weights / "config.json").write_text("{}")
    cases = [
        (["--mode", "half-open"], "mode must be one of"),
        (["--envs", "99"], "no environment env99"),
        (["--sum", "nosuchsum"], "unknown summarizer"),
        (["--apm", "bart=" + str(tmp_path / "missing-ckpt")], "missing-ckpt"),
        (["--apm", "bart=" + str(no_weights)], "no-weights"),
        (["--seeds", "0,x"], "integer seeds"),
    ]
    for args, needle in cases:
        result = runner.invoke(app, ["run", *args, "--output", str(out), "--no-progress"])
        assert result.exit_code in (1, 2), (args, result.output)
        assert needle in result.output.replace("\n", ""), (args, result.output)
        assert "Traceback" not in result.output
        assert not out.exists(), args
    toml = tmp_path / "run.toml"
    toml.write_text('apm = "gold"\nbeams = 4\n')
    result = runner.invoke(app, ["run", "--config", str(toml), "--output", str(out)])
    flat = result.output.replace("\n", "")
    assert result.exit_code == 2 and "beams" in flat and "run.toml" in flat
    run(_cfg(output=tmp_path / "x", metrics=FAST, progress=False, limit=2))
    with pytest.raises(ConfigError, match="different settings"):
        run(_cfg(output=tmp_path / "x", apm="gold", metrics=FAST, progress=False, limit=2))


@pytest.fixture
def pixels_sum(monkeypatch: pytest.MonkeyPatch) -> str:
    """Registers ``--sum pixels`` (a torch-free SUM that reads the image) for one test."""
    from vheval.models.registry import SUMMARIZERS

    from .pipeline_helpers import build_pixels

    monkeypatch.setattr(SUMMARIZERS, "_entries", dict(SUMMARIZERS._entries))
    monkeypatch.setattr(SUMMARIZERS, "_loaded", dict(SUMMARIZERS._loaded))
    SUMMARIZERS.add("pixels", build_pixels)
    return "pixels"


def test_prerendered_observations_with_a_broken_image(tmp_path: Path, pixels_sum: str) -> None:
    from PIL import Image

    from vheval.pipeline.selection import select

    episodes = select(_cfg(limit=3)).episodes
    lines = []
    for i, ep in enumerate(episodes):
        image = tmp_path / f"img{i}.png"
        if i == 1:
            image.write_bytes(b"not an image")
        else:
            Image.new("RGB", (32, 32), (i * 40, 0, 0)).save(image)
        lines.append(json.dumps({"episode_id": ep.id, "step": 0, "view": "auto",
                                 "image": image.name}))
    manifest = tmp_path / "obs.jsonl"
    manifest.write_text("\n".join(lines) + "\n")
    result = run(_cfg(sum=pixels_sum, observations=manifest, limit=3, output=tmp_path / "run",
                      metrics=FAST, progress=False))
    recs = read_records(result.run_dir / "records.jsonl")
    stages = [r["failure_stage"] for r in recs]
    assert stages[1] == "summary" and recs[1]["error_category"] == "observation:corrupt"
    assert recs[0]["observation"] == str(tmp_path / "img0.png")
    assert stages[0] != "summary" and stages[2] != "summary"


def test_rerun_of_a_complete_run_loads_no_model(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    import vheval.models
    from vheval.pipeline import runner

    monkeypatch.setattr(runner, "git_commit", lambda: "fixed")
    cfg = _cfg(output=tmp_path / "run", metrics=FAST, progress=False, limit=4)
    first = run(cfg)

    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("a finished run must not build models again")

    build = vheval.models.build_summarizer
    monkeypatch.setattr(vheval.models, "build_summarizer", refuse)
    again = run(cfg)
    assert again.n_new == 0 and again.n_records == first.n_records
    assert again.scores == first.scores
    # other settings are another run: models are built (and refused here)
    with pytest.raises(AssertionError, match="must not build"):
        run(_cfg(output=tmp_path / "other", metrics=FAST, progress=False, limit=3))
    # an edited record is not "the same run": the full path resumes and re-scores
    monkeypatch.setattr(vheval.models, "build_summarizer", build)
    path = first.run_dir / "records.jsonl"
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-1]) + "\n")  # drop one record
    resumed = run(cfg)
    assert resumed.n_new == 1 and resumed.scores == first.scores


def test_without_java_execution_is_still_scored_and_a_rerun_scores_text(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = _cfg(output=tmp_path / "run", metrics=FAST, progress=False, limit=3)
    path = os.environ.get("PATH", "")
    monkeypatch.delenv("VHEVAL_JAVA", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "no-java-here"))
    blind = run(cfg)
    rows = {(r["env"], r["split"], r["target"], r["metric"]): r["value"]
            for r in blind.scores["rows"]}
    assert rows[("all", "all", "program", "Bleu_1")] is None
    assert rows[("all", "all", "execution", "exec_rate")] is not None
    assert blind.scores["text_scored"] is False and "Bleu_1" in blind.scores["unavailable"]
    monkeypatch.setenv("PATH", path)
    seeing = run(cfg)
    assert seeing.n_new == 0 and seeing.scores["text_scored"] is True
    rows = {(r["env"], r["split"], r["target"], r["metric"]): r["value"]
            for r in seeing.scores["rows"]}
    assert rows[("all", "all", "program", "Bleu_1")] is not None
