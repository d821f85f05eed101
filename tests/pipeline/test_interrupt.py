"""Ctrl-C (SIGINT) mid-run, then the same command again: the records written before the stop
are kept, the manifest says ``interrupted``, the rerun adds only what is missing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vheval.pipeline import read_records

HERE = Path(__file__).resolve().parent
FAST = ("Bleu_1", "ROUGE_L")

pytestmark = [pytest.mark.java, pytest.mark.slow]


def _cmd(out: Path) -> list[str]:
    return [sys.executable, str(HERE / "slow_run.py"), "run", "--sum", "oracle",
            "--apm", "slow=0.05", "--batch-size", "1", "--limit", "12", "--output", str(out),
            "--metrics", ",".join(FAST), "--no-progress"]


def test_ctrl_c_then_rerun_resumes(tmp_path: Path) -> None:
    env = {**os.environ, "VHEVAL_CACHE": str(tmp_path / "cache")}
    out = tmp_path / "run"
    records = out / "records.jsonl"
    # a pytest-xdist worker ignores SIGINT and a child inherits an ignored signal: handle it
    # while starting the child (exec resets a handled signal to the default), so the child's
    # Python installs its KeyboardInterrupt handler as in a terminal
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        proc = subprocess.Popen(_cmd(out), env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT)
    finally:
        signal.signal(signal.SIGINT, previous)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if records.exists() and records.read_bytes().count(b"\n") >= 3:
            break
        time.sleep(0.01)
    assert proc.poll() is None, proc.communicate()[0].decode()[-2000:]
    proc.send_signal(signal.SIGINT)  # what Ctrl-C sends
    output = proc.communicate(timeout=60)[0].decode()
    assert proc.returncode != 0, output[-2000:]
    done = records.read_bytes().count(b"\n")
    assert 3 <= done < 12, "the stop must land mid-run"
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted", manifest.get("status")
    assert not (out / "scores.json").exists()

    again = subprocess.run(_cmd(out), env=env, capture_output=True, text=True, timeout=300,
                           check=False)
    assert again.returncode == 0, again.stdout[-2000:] + again.stderr[-2000:]
    got = read_records(records)
    keys = [(r["episode_id"], r["seed"]) for r in got]
    assert len(got) == 12 and len(set(keys)) == 12  # none lost, none twice
    sessions = json.loads((out / "manifest.json").read_text())["sessions"]
    assert [s["status"] for s in sessions] == ["interrupted", "complete"]
    assert sessions[1]["new_records"] == 12 - done
