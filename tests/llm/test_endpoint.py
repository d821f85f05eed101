"""`vheval run --apm openai=...` end to end against a real `transformers serve` (a tiny GPT-2
trained here on the demo's training programs), behind a counting proxy: records, caching
(a rerun sends no request), retry on an injected 503, the concurrency bound, budgets that
stop cleanly and resume, exit 2 for a wrong URL / unknown model / refused key, and the API
key written nowhere."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.llm.proxy import CountingProxy

pytest.importorskip("openai")
pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")
pytestmark = [pytest.mark.slow, pytest.mark.models]

KEY = "sk-vheval-test-0123456789abcdefSECRET"


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[str, str]]:
    """(base URL, model name) of a running ``transformers serve`` with the tiny chat LM."""
    import torch

    from vheval.data import load_benchmark
    from vheval.models.llm.serve import LocalServer
    from vheval.models.llm.tiny import build_tiny_chat_lm
    from vheval.pipeline.selection import training_episodes

    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("llm")
    model = build_tiny_chat_lm(training_episodes(load_benchmark("demo")), root / "tiny-lm")
    with LocalServer(model, log=root / "serve.log") as srv:
        yield srv.base_url, str(model)


@pytest.fixture
def env(tmp_path: Path) -> dict[str, str]:
    return {**os.environ, "OPENAI_API_KEY": KEY, "VHEVAL_CACHE": str(tmp_path / "cache"),
            "VHEVAL_PURE_PYTHON": "1", "NO_COLOR": "1", "COLUMNS": "200"}


def _vheval(args: list[str], env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "vheval_cli.app", *args], env=env,
                          capture_output=True, text=True, timeout=600, check=False)


def _run_args(model: str, url: str, out: Path, *extra: str) -> list[str]:
    return ["run", "--sum", "oracle", "--apm", f"openai={model}", "--base-url", url,
            "--limit", "6", "--max-tokens", "48", "--metrics", "Bleu,ROUGE_L", "--output", str(out),
            "--no-progress", *extra]


def _nowhere(key: str, *roots: Path, texts: tuple[str, ...] = ()) -> None:
    for text in texts:
        assert key not in text
    for root in roots:
        for path in root.rglob("*"):
            if path.is_file():
                assert key.encode() not in path.read_bytes(), path


def test_run_records_cache_retry_concurrency_and_no_key(
        server: tuple[str, str], env: dict[str, str], tmp_path: Path) -> None:
    url, model = server
    with CountingProxy(url) as proxy:
        proxy.fail_next = 1  # the first chat request gets a 503: retried, not a failure
        out = tmp_path / "run"
        first = _vheval(_run_args(model, proxy.base_url, out, "--batch-size", "6",
                                  "--max-concurrency", "2"), env)
        assert first.returncode == 0, first.stderr
        assert proxy.failed_on_purpose == 1 and proxy.chat_requests == 6
        assert proxy.max_in_flight == 2  # six requests, two at a time
        assert proxy.keys_seen == {f"Bearer {KEY}"}  # the key was used...
        records = [json.loads(line) for line in (out / "records.jsonl").read_text().splitlines()]
        assert len(records) == 6
        for rec in records:  # every reply became a program or a recorded verdict
            assert rec["predicted_program"] or rec["error_category"] == "empty_output"
            assert rec["failure_stage"] in (None, "action", "execution")
        manifest = json.loads((out / "manifest.json").read_text())
        usage = manifest["llm_usage"]
        assert (usage["requests"], usage["retries"], usage["replies"]) == (7, 1, 6)
        assert usage["prompt_tokens"] > 0 and usage["completion_tokens"] > 0
        apm = manifest["models"]["apm"]
        assert apm["args"] == {"model": model, "base_url": proxy.base_url}
        assert apm["prompt"]["name"] == "vh-program" and apm["prompt"]["digest"].startswith("sha256:")
        assert "Task: {{ task_title }}" in apm["prompt"]["user"]
        assert "LLM: 7 requests (1 retries" in first.stdout

        again = _vheval(_run_args(model, proxy.base_url, out, "--batch-size", "6",
                                  "--max-concurrency", "2"), env)
        assert again.returncode == 0, again.stderr
        fresh = _vheval(_run_args(model, proxy.base_url, tmp_path / "run2", "--batch-size", "3"),
                        env)
        assert fresh.returncode == 0, fresh.stderr
        assert proxy.chat_requests == 6  # neither the rerun nor a new run dir asked again
        assert (tmp_path / "run2" / "records.jsonl").read_text().count("\n") == 6
    _nowhere(KEY, tmp_path, texts=(first.stdout, first.stderr, again.stdout, again.stderr,
                                   fresh.stdout, fresh.stderr))


def test_budget_stops_cleanly_and_the_rerun_resumes(
        server: tuple[str, str], env: dict[str, str], tmp_path: Path) -> None:
    url, model = server
    out = tmp_path / "run"
    with CountingProxy(url) as proxy:
        args = _run_args(model, proxy.base_url, out, "--batch-size", "2",
                         "--max-concurrency", "1")
        stopped = _vheval([*args, "--max-requests", "3"], env)
        assert stopped.returncode == 2, stopped.stdout + stopped.stderr
        assert "--max-requests 3" in stopped.stderr and "rerun" in stopped.stderr
        assert proxy.chat_requests == 3
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["status"] == "stopped"
        assert manifest["sessions"][-1]["llm_usage"]["requests"] == 3
        assert (out / "records.jsonl").read_text().count("\n") == 2  # the first batch
        resumed = _vheval(args, env)
        assert resumed.returncode == 0, resumed.stderr
        assert proxy.chat_requests == 6  # the third reply came from the cache
        manifest = json.loads((out / "manifest.json").read_text())
        assert manifest["status"] == "complete"
        assert manifest["llm_usage"]["requests"] == 6
        assert manifest["sessions"][-1]["llm_usage"]["cached_replies"] == 1


def _in_process(args: list[str], env: dict[str, str], monkeypatch: pytest.MonkeyPatch
                ) -> tuple[int, str]:
    """The CLI in this process (the checks that stop before any episode: no import cost)."""
    from typer.testing import CliRunner
    from vheval_cli.app import app

    for key in ("OPENAI_API_KEY", "VHEVAL_CACHE"):
        monkeypatch.setenv(key, env[key])
    result = CliRunner().invoke(app, args)
    return result.exit_code, result.output  # stdout and stderr


def test_wrong_url_unknown_model_refused_key_and_lost_endpoint(
        server: tuple[str, str], env: dict[str, str], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.models.llm.serve import free_port

    url, model = server
    nothing = f"http://127.0.0.1:{free_port()}/v1"
    outputs = []
    code, out = _in_process(_run_args(model, nothing, tmp_path / "a"), env, monkeypatch)
    outputs.append(out)
    assert code == 2 and nothing in out and model in out
    code, out = _in_process(_run_args("no-such-model", url, tmp_path / "b"), env, monkeypatch)
    outputs.append(out)
    assert code == 2 and "'no-such-model'" in out and model in out  # and what it does serve
    code, out = _in_process(_run_args(model, url.removesuffix("/v1"), tmp_path / "c"), env,
                            monkeypatch)
    outputs.append(out)
    assert code == 2 and "/v1" in out
    with CountingProxy(url) as proxy:
        proxy.refuse_key = True
        code, out = _in_process(_run_args(model, proxy.base_url, tmp_path / "d"), env,
                                monkeypatch)
        outputs.append(out)
        assert code == 2 and "refused the API key" in out
        assert proxy.base_url in out and "OPENAI_API_KEY" in out
        assert proxy.keys_seen == {f"Bearer {KEY}"}  # echoed back by the server, redacted here
        proxy.refuse_key = False
        proxy.fail_next = 10**6  # the endpoint goes away mid-run: stop, do not score it
        lost = _vheval(_run_args(model, proxy.base_url, tmp_path / "e", "--max-retries", "1"),
                       env)
        outputs.append(lost.stdout + lost.stderr)
        assert lost.returncode == 3 and "did not answer" in lost.stderr
        assert proxy.chat_requests == 0 and proxy.failed_on_purpose == 2 * 6  # 1 retry each
        assert json.loads((tmp_path / "e" / "manifest.json").read_text())["status"] == "stopped"
    _nowhere(KEY, tmp_path, texts=tuple(outputs))


def test_closed_loop_asks_for_one_step_at_a_time(server: tuple[str, str], tmp_path: Path
                                                 ) -> None:
    from vheval.models.llm.adapter import OpenAIPlanner
    from vheval.models.llm.settings import LLMSettings
    from vheval.models.types import ActionRequest

    url, model = server
    with CountingProxy(url) as proxy:
        planner = OpenAIPlanner(model)
        planner.configure(LLMSettings(base_url=proxy.base_url, max_tokens=16), None)
        ask = ActionRequest("e", "env1", "Watch TV", "Sit and watch.", "I am in the living room.",
                            ("[WALK] <living_room> (1)",), "next_step")
        [step] = planner.predict([ask])
        assert proxy.chat_requests == 1
    assert "\n" not in step or step.startswith("# parse_error:")  # one step, [END], or why not
    assert "[WALK] <living_room> (1)" in planner.messages(ask)[-1]["content"]


def test_bench_llm_against_the_same_server(server: tuple[str, str]) -> None:
    from vheval.bench.llm import bench_llm

    url, model = server
    rows = bench_llm(base_url=url, model=model, requests=3, concurrency=3, repeats=1,
                     max_tokens=8)
    assert [(r.mode, r.concurrency, r.requests) for r in rows] == [
        ("one-at-a-time", 1, 3), ("concurrent", 3, 3)]
    assert rows[0].speedup == 1.0 and rows[1].speedup > 0
    assert all(r.outputs_equal and r.requests_per_s > 0 and r.completion_tokens_per_s > 0
               for r in rows)  # greedy: the same replies either way
