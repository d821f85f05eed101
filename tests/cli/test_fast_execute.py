"""``vheval execute`` without Typer (``vheval_cli.fast_execute``) behaves as the Typer command:
the same output file, stdout, stderr and exit code; anything it does not read goes to Typer."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from vheval_cli.fast_execute import parse_plain

FAST = "from vheval_cli.app import main; main()"
TYPER = "from vheval_cli.app import app; app()"


def _run(code: str, args: list[str], cwd: Path) -> tuple[int, str, str]:
    env = dict(os.environ, COLUMNS="80")
    p = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                       cwd=cwd, env=env, check=False)
    return p.returncode, p.stdout, p.stderr


@pytest.mark.parametrize("argv", [
    ["execute", "--input", "a", "--output", "b"],
    ["execute", "--output=b", "--input=a", "--semantics", "vh-current", "--id-mode=class",
     "--jobs", "2", "--equivalence", "e.json"],
])
def test_plain_command_lines_are_read(argv: list[str]) -> None:
    opts = parse_plain(argv)
    assert opts is not None and opts["--input"] == "a" and opts["--output"] == "b"


@pytest.mark.parametrize("argv", [
    [], ["check", "p.txt"], ["execute", "--help"], ["execute", "--input", "a"],
    ["execute", "--input", "a", "--output", "b", "--help"],
    ["execute", "--input", "a", "--output", "b", "--jobs", "0"],
    ["execute", "--input", "a", "--output", "b", "--jobs", "+2"],
    ["execute", "--input", "a", "--output", "b", "--input", "c"],
    ["execute", "--input", "a", "--output", "b", "--semantics"],
    ["execute", "--input", "a", "--output", "-"],
    ["execute", "--input", "a", "--output", "b", "--bogus", "x"],
    ["execute", "-i", "a", "--output", "b"],
])
def test_other_command_lines_go_to_typer(argv: list[str]) -> None:
    assert parse_plain(argv) is None


def _cases(tmp_path: Path, shared_vh: Path) -> list[list[str]]:
    graph = shared_vh / "example_graphs" / "TrimmedTestScene1_graph.json"
    inp = tmp_path / "in.jsonl"
    rows = [{"id": 1, "program_text": "[WALK] <computer> (417)\n[SWITCHON] <computer> (417)",
             "graph": str(graph)},
            {"id": 2, "program_text": "[WALK] <tv> (1)\n[SWITCHON] <tv> (1)", "graph": str(graph)},
            {"id": 3, "program_text": "[GRAB] <mug> (1)", "graph": "missing.json"}]
    inp.write_text("".join(json.dumps(r) + "\n" for r in rows) + "not json\n")
    eq = shared_vh / "resources" / "class_name_equivalence.json"
    return [
        ["execute", "--input", str(inp), "--output", "out.jsonl"],
        ["execute", "--input", str(inp), "--output=out.jsonl", "--semantics", "vh-current",
         "--id-mode", "class", "--equivalence", str(eq)],
        ["execute", "--input", str(inp), "--output", "out.jsonl", "--jobs", "2"],
        ["execute", "--input", str(inp), "--output", "out.jsonl", "--semantics", "vh-1999"],
        ["execute", "--input", str(inp), "--output", "out.jsonl", "--id-mode", "bogus"],
        ["execute", "--input", "absent.jsonl", "--output", "out.jsonl"],
        ["execute", "--input", str(inp), "--output", str(inp)],
        ["execute", "--input", str(inp), "--output", "out.jsonl", "--equivalence", str(inp)],
    ]


def test_same_output_messages_and_exit_codes_as_typer(tmp_path: Path, shared_vh: Path) -> None:
    for n, args in enumerate(_cases(tmp_path, shared_vh)):
        got = {}
        for name, code in (("fast", FAST), ("typer", TYPER)):
            d = tmp_path / f"{name}{n}"
            d.mkdir()
            rc, out, err = _run(code, args, d)
            result = d / "out.jsonl"
            got[name] = (rc, out.replace(str(d), "<dir>"), err.replace(str(d), "<dir>"),
                         result.read_bytes() if result.exists() else None)
        assert got["fast"] == got["typer"], args
    assert got["fast"][0] == 2  # the last case: an equivalence file that is not JSON


def test_plain_execute_imports_neither_typer_nor_pydantic(tmp_path: Path,
                                                          shared_vh: Path) -> None:
    args = _cases(tmp_path, shared_vh)[0]
    code = (FAST.replace("main()", "import atexit; atexit.register(lambda: print(sorted("
            "m for m in ('typer', 'click', 'pydantic') if m in sys.modules))); main()"))
    rc, out, _ = _run("import sys; " + code, args, tmp_path)
    assert rc == 0 and out.strip().endswith("[]"), out


def test_help_still_goes_to_typer(tmp_path: Path) -> None:
    rc, out, _ = _run(FAST, ["execute", "--help"], tmp_path)
    assert rc == 0 and "--input" in out and "Usage" in out
    rc, _, err = _run(FAST, ["execute", "--input", "a", "--output", "b", "--jobs", "0"], tmp_path)
    assert rc == 2 and "--jobs" in err
