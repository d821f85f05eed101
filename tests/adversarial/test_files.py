"""Files a command must never destroy (issue 22, items 1-4).

Every path a command reads is refused as its output (same path or inode); devices, FIFOs and
``-`` are written through, never replaced; a symlinked output is refused; lock files are never
followed or truncated; a folder vheval did not write is refused unless ``--force``.
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from vheval.fileio import MARKER

from .conftest import copy_run, digest, invoke

GRAPH = {"nodes": [{"id": 1, "class_name": "kitchen", "category": "Rooms"},
                   {"id": 2, "class_name": "character", "category": "Characters"}],
         "edges": [{"from_id": 2, "relation_type": "INSIDE", "to_id": 1}]}
CLI = [sys.executable, "-c", "from vheval_cli.app import main; main()"]


def _request(graph: str) -> str:
    return json.dumps({"id": 1, "program_text": "[Walk] <kitchen> (1)", "graph": graph}) + "\n"


@pytest.fixture
def graph(tmp_path: Path) -> Path:
    path = tmp_path / "gvictim.json"
    path.write_text(json.dumps(GRAPH), encoding="utf-8")
    return path


@pytest.fixture
def run(tmp_path: Path) -> Path:
    return copy_run("oracle-retrieval", tmp_path)


# ------------------------------------------------------------------ 1. inputs are never outputs

@pytest.mark.parametrize("jobs", ["1", "2"])
def test_execute_output_is_a_graph_named_in_the_input(tmp_path: Path, graph: Path,
                                                      jobs: str) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text(_request("gvictim.json"), encoding="utf-8")
    invoke(["execute", "--input", inp, "--output", graph, "--jobs", jobs], code=2,
           inputs=[inp, graph], message="the graph named in")


def test_execute_output_is_a_hard_link_of_a_graph(tmp_path: Path, graph: Path) -> None:
    os.link(graph, tmp_path / "alias.json")
    inp = tmp_path / "in.jsonl"
    inp.write_text(_request("alias.json"), encoding="utf-8")
    invoke(["execute", "--input", inp, "--output", graph], code=2, inputs=[inp, graph],
           message="also an input")


def test_execute_output_is_the_equivalence_file(tmp_path: Path, graph: Path) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text(_request(str(graph)), encoding="utf-8")
    eqv = tmp_path / "eqv.json"
    eqv.write_text("{}", encoding="utf-8")
    invoke(["execute", "--input", inp, "--output", eqv, "--equivalence", eqv], code=2,
           inputs=[inp, eqv, graph], message="also an input")


def test_execute_output_is_the_input_through_a_hard_link(tmp_path: Path, graph: Path) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text(_request(str(graph)), encoding="utf-8")
    os.link(inp, tmp_path / "same.jsonl")
    invoke(["execute", "--input", inp, "--output", tmp_path / "same.jsonl"], code=2,
           inputs=[inp], message="also an input")


def test_train_out_is_the_init_checkpoint(tmp_path: Path) -> None:
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "config.json").write_text("{}")
    invoke(["train", "apm", "--arch", "bart", "--init", ckpt, "--out", ckpt], code=2,
           inputs=[ckpt], message="also an input")


def test_render_out_is_the_geometry_graph(graph: Path, tmp_path: Path) -> None:
    geo = tmp_path / "geo.json"
    geo.write_text(json.dumps(GRAPH))
    invoke(["render", "--graph", graph, "--geometry", geo, "--out", geo], code=2,
           inputs=[graph, geo], message="also an input")


# ------------------------------------------------------------------ 2. devices, FIFOs, -, links

def _ok_input(tmp_path: Path, graph: Path) -> Path:
    inp = tmp_path / "in.jsonl"
    inp.write_text(_request(str(graph)), encoding="utf-8")
    return inp


def test_execute_to_a_character_device_writes_through(tmp_path: Path, graph: Path) -> None:
    dev = tmp_path / "null"
    try:
        os.mknod(dev, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except PermissionError:
        dev.symlink_to("/dev/null")  # not root: the system's /dev/null through a link
    invoke(["execute", "--input", _ok_input(tmp_path, graph), "--output", dev], code=0)
    assert stat.S_ISCHR(os.stat(dev).st_mode)  # still a device, never replaced by a file


def test_execute_to_a_fifo_with_a_reader(tmp_path: Path, graph: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []

    def read() -> None:
        with open(fifo, "rb") as fh:
            got.append(fh.read())

    reader = threading.Thread(target=read)
    reader.start()
    try:
        import time

        time.sleep(0.2)  # the reader opens first (a FIFO without one is refused, below)
        invoke(["execute", "--input", _ok_input(tmp_path, graph), "--output", fifo], code=0)
    finally:
        reader.join(timeout=30)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert json.loads(got[0])["line"] == 1


def test_execute_to_a_fifo_without_a_reader_is_refused(tmp_path: Path, graph: Path) -> None:
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    invoke(["execute", "--input", _ok_input(tmp_path, graph), "--output", fifo], code=2,
           message="nobody reads")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_execute_to_stdout(tmp_path: Path, graph: Path) -> None:
    out = invoke(["execute", "--input", _ok_input(tmp_path, graph), "--output", "-"], code=0)
    assert json.loads(out.stdout.splitlines()[0])["line"] == 1  # verdicts first, on stdout
    assert not (Path.cwd() / "-").exists()


def test_a_symlinked_output_is_refused_and_its_target_kept(tmp_path: Path, graph: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    link = tmp_path / "out.jsonl"
    link.symlink_to(victim)
    invoke(["execute", "--input", _ok_input(tmp_path, graph), "--output", link], code=2,
           inputs=[victim], message="symbolic link")
    assert link.is_symlink()


def test_compare_markdown_to_a_link_to_stdout_does_not_hang(run: Path, tmp_path: Path) -> None:
    link = tmp_path / "summary.md"
    link.symlink_to("/proc/self/fd/1")
    done = subprocess.run([*CLI, "compare", str(run), str(run), "--markdown", str(link)],
                          capture_output=True, timeout=120, check=False,
                          env={**os.environ, "COLUMNS": "120"})
    assert done.returncode == 0, done.stderr.decode()
    assert b"| " in done.stdout  # the Markdown went to the pipe
    assert link.is_symlink()


def test_compare_markdown_to_dev_null_keeps_the_device(run: Path, tmp_path: Path) -> None:
    link = tmp_path / "null.md"
    link.symlink_to(os.devnull)
    invoke(["compare", run, run, "--markdown", link], code=0)
    assert stat.S_ISCHR(os.stat(os.devnull).st_mode) and link.is_symlink()


# ------------------------------------------------------------------ 3. lock files

def _run_args(out: Path) -> list[object]:
    return ["run", "--sum", "oracle", "--apm", "gold", "--limit", "1", "--metrics", "Bleu",
            "--no-progress", "--output", out]


def test_a_planted_lock_symlink_is_refused_and_its_target_kept(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "run"
    out.mkdir()
    (out / ".lock").symlink_to(victim)
    invoke(_run_args(out), code=2, inputs=[victim], message="symbolic link")
    assert victim.read_text() == "precious"


def test_a_lock_that_is_not_a_regular_file_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    os.mkfifo(out / ".lock")
    invoke(_run_args(out), code=2, message="not a regular file")


def test_a_hard_linked_lock_is_not_truncated(tmp_path: Path) -> None:
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "run"
    out.mkdir()
    os.link(victim, out / ".lock")
    invoke(_run_args(out), code=0)
    assert victim.read_text() == "precious"


# ------------------------------------------------------------------ 4. folders vheval did not write

def test_report_refuses_a_users_folder_unless_force(run: Path, tmp_path: Path) -> None:
    out = tmp_path / "mine"
    out.mkdir()
    (out / "report.md").write_text("my notes")
    invoke(["report", run, "--out", out, "--format", "md"], code=2, inputs=[run],
           outputs=[out], message="--force")
    invoke(["report", run, "--out", out, "--format", "md", "--force"], code=0)
    assert (out / MARKER).is_file() and "my notes" not in (out / "report.md").read_text()
    invoke(["report", run, "--out", out, "--format", "md,csv"], code=0)  # now vheval's


def test_report_into_a_new_folder_then_again(run: Path, tmp_path: Path) -> None:
    out = tmp_path / "r"
    invoke(["report", run, "--out", out, "--format", "md"], code=0)
    invoke(["report", run, "--out", out, "--format", "md"], code=0)


def test_report_refuses_a_folder_of_another_vheval_kind(run: Path, tmp_path: Path) -> None:
    out = tmp_path / "bench"
    out.mkdir()
    (out / MARKER).write_text(json.dumps({"written_by": "vheval", "kind": "checkpoint"}))
    (out / "config.json").write_text("{}")
    invoke(["report", run, "--out", out, "--format", "md"], code=2, outputs=[out],
           message="another vheval command")


def test_a_failed_report_leaves_no_folder(tmp_path: Path) -> None:
    out = tmp_path / "never"
    invoke(["report", tmp_path / "missing-run", "--out", out], code=2, outputs=[out])
    assert not out.exists()


def test_tables_refuses_a_users_folder(tmp_path: Path) -> None:
    grid = tmp_path / "grid.toml"
    grid.write_text('name = "g"\n')
    out = tmp_path / "mine"
    out.mkdir()
    (out / "tidy.csv").write_text("mine")
    invoke(["tables", "--grid", grid, "--out", out], code=2, inputs=[grid], outputs=[out],
           message="did not write")


@pytest.mark.parametrize("sub", ["", "seed-0"])
def test_train_refuses_a_users_folder(tmp_path: Path, sub: str) -> None:
    out = tmp_path / "ckpt"
    (out / sub).mkdir(parents=True)
    (out / sub / "config.json").write_text('{"mine": true}')
    (out / sub / "tokenizer.json").write_text('{"mine": true}')
    args = ["train", "apm", "--arch", "bart", "--out", out, "--steps", "1"]
    invoke(args + (["--seeds", "0"] if sub else []), code=2, outputs=[out],
           message="did not write")


def test_train_out_is_an_existing_file(tmp_path: Path) -> None:
    out = tmp_path / "ckpt"
    out.write_text("mine")
    invoke(["train", "apm", "--arch", "bart", "--out", out], code=2, outputs=[out],
           message="is a file")


def test_a_failed_training_leaves_no_folder(tmp_path: Path) -> None:
    out = tmp_path / "ckpt"
    invoke(["train", "apm", "--arch", "bart", "--init", tmp_path / "nope", "--out", out],
           code=2, outputs=[out])
    assert not out.exists()


def test_data_build_refuses_the_data_root(tmp_path: Path) -> None:
    root = tmp_path / "data"
    root.mkdir()
    (root / "keep.txt").write_text("x")
    invoke(["data", "build", "--benchmark", "vh7", "--data", root, "--out", root], code=2,
           inputs=[root], message="data root")


def test_data_build_refuses_a_users_benchmark_folder(tmp_path: Path) -> None:
    root = tmp_path / "data"
    root.mkdir()
    out = tmp_path / "benchmarks"
    (out / "vh7").mkdir(parents=True)
    (out / "vh7" / "notes.txt").write_text("mine")
    invoke(["data", "build", "--benchmark", "vh7", "--data", root, "--out", out], code=2,
           inputs=[root], outputs=[out], message="did not write")
    assert digest(out / "vh7" / "notes.txt") is not None
