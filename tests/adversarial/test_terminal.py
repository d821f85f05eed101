"""Text that must stay text on a terminal (issue 22, items 11-12).

Rich markup in user-supplied strings is never interpreted (no MarkupError exit 3, no lost
text, no hyperlink), and ESC/OSC/C1/bidi characters never reach the terminal raw: they are
shown as the HTML report shows them (control pictures, ⟨U+…⟩).
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path

import pytest
from rich.table import Table

from vheval.terminal import SafeConsole, safe, styled

from .conftest import copy_run, invoke

RAW = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")
OSC = "\x1b]0;pwned\x07"
GRAPH = {"nodes": [{"id": 1, "class_name": "kitchen", "category": "Rooms"},
                   {"id": 2, "class_name": "character", "category": "Characters"}],
         "edges": [{"from_id": 2, "relation_type": "INSIDE", "to_id": 1}]}


def _flat(text: str) -> str:
    """Text with all white space removed: Rich wraps long paths at any character, and a
    needle without white space is then still found."""
    return "".join(text.split())


def _run_args(out: Path, *extra: object) -> list[object]:
    return ["run", "--sum", "oracle", "--apm", "gold", "--limit", "1", "--metrics", "Bleu",
            "--no-progress", "--output", out, *extra]


# ------------------------------------------------------------------ 11. markup stays text

@pytest.mark.parametrize("name", ["x[/]", "y[red]z", "[link=https://evil.example]w[/link]",
                                  "b[bold"])
def test_run_output_with_markup_in_its_name(tmp_path: Path, name: str) -> None:
    res = invoke(_run_args(tmp_path / name), code=0)
    assert _flat(f"run directory: {tmp_path / name}") in _flat(res.stdout)


def test_precomputed_summaries_with_markup_in_their_name(tmp_path: Path) -> None:
    (tmp_path / "a[").mkdir()
    summaries = tmp_path / "a[/]x[bold].jsonl"
    summaries.write_text("", encoding="utf-8")
    res = invoke(["run", "--sum", f"precomputed={summaries}", "--apm", "gold", "--limit", "1",
                  "--metrics", "Bleu", "--no-progress", "--output", tmp_path / "r"], code=0)
    assert "a[/]x[bold].jsonl" in _flat(res.stdout)


def test_render_out_with_markup_in_its_name(tmp_path: Path) -> None:
    graph = tmp_path / "g.json"
    graph.write_text(json.dumps(GRAPH), encoding="utf-8")
    (tmp_path / "r[").mkdir()
    out = tmp_path / "r[/]obs.png"
    res = invoke(["render", "--graph", graph, "--out", out], code=0, inputs=[graph])
    assert out.is_file() and "r[/]obs.png" in _flat(res.stdout)


def _renamed_env(tmp_path: Path, env: str) -> Path:
    """A demo run whose env1 is called ``env`` in scores.json and records.jsonl."""
    run = copy_run("oracle-retrieval", tmp_path)
    scores = json.loads((run / "scores.json").read_text(encoding="utf-8"))
    for row in scores["rows"]:
        if row["env"] == "env1":
            row["env"] = env
    (run / "scores.json").write_text(json.dumps(scores), encoding="utf-8")
    lines = []
    for line in (run / "records.jsonl").read_text(encoding="utf-8").splitlines():
        rec = json.loads(line)
        if rec.get("env_id") == "env1":
            rec["env_id"] = env
        lines.append(json.dumps(rec))
    (run / "records.jsonl").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return run


@pytest.mark.parametrize("env", ["[/]", "[link=https://evil.example]env1", f"env{OSC}1"])
def test_compare_with_markup_or_escapes_in_an_environment_name(
        tmp_path: Path, env: str) -> None:
    run = _renamed_env(tmp_path, env)
    res = invoke(["compare", run, run, "--metric", "exec_rate"], code=0, inputs=[run])
    assert "internal error" not in res.stderr
    assert not RAW.search(res.stdout + res.stderr)
    if "[" in env:
        # markup taken as markup would vanish; the name's head survives Rich's wrapping of a
        # table cell (at 80 columns the env column wraps the rest onto the next lines)
        assert _flat(env)[:6] in _flat(res.stdout)


def test_an_error_message_with_markup_is_printed_as_is(tmp_path: Path) -> None:
    res = invoke(["check", tmp_path / "p[/]x[red].txt", "--graph", tmp_path / "g.json"], code=2)
    assert "p[/]x[red].txt" in _flat(res.stderr)


# ------------------------------------------------------------------ 12. escapes made visible

def test_check_shows_escapes_in_program_text_visibly(tmp_path: Path) -> None:
    graph = tmp_path / "g.json"
    graph.write_text(json.dumps(GRAPH), encoding="utf-8")
    prog = tmp_path / "p.txt"
    prog.write_text(f"[Walk] <kitchen> (1)\n[Grab] <cup{OSC}> (7) \x1b[31mred\n"
                    "[Open] <door> (9)\n", encoding="utf-8")
    res = invoke(["check", prog, "--graph", graph], code=1)
    assert not RAW.search(res.stdout + res.stderr)
    assert "␛" in res.stdout


def test_graph_class_names_with_escapes_in_check(tmp_path: Path) -> None:
    graph = tmp_path / "g.json"
    hostile = json.loads(json.dumps(GRAPH))
    hostile["nodes"][0]["class_name"] = f"kit{OSC}chen\u202e"
    graph.write_text(json.dumps(hostile), encoding="utf-8")
    prog = tmp_path / "p.txt"
    prog.write_text(f"[Walk] <kit{OSC}chen\u202e> (1)\n", encoding="utf-8")
    res = invoke(["check", prog, "--graph", graph], code=1)
    assert not RAW.search(res.stdout + res.stderr)


def test_file_names_with_escapes_in_errors(tmp_path: Path) -> None:
    res = invoke(["check", tmp_path / f"p{OSC}.txt", "--graph", tmp_path / "g.json"], code=2)
    assert not RAW.search(res.stderr) and "␛]0;pwned␇" in res.stderr


def test_run_warning_and_names_with_escapes(tmp_path: Path) -> None:
    res = invoke(_run_args(tmp_path / f"r{OSC}\u202e"), code=0)
    assert not RAW.search(res.stdout + res.stderr)
    assert "⟨RLO⟩" in res.stdout


# ------------------------------------------------------------------ the helper itself

def _render(*objects: object, terminal: bool = True) -> str:
    buf = io.StringIO()
    console = SafeConsole(file=buf, force_terminal=terminal, width=100,
                          color_system="standard" if terminal else None)
    for obj in objects:
        console.print(obj)
    return buf.getvalue()


def test_safe_console_keeps_its_own_styles_and_shows_every_other_escape() -> None:
    table = Table("env", title=f"t{OSC}[/]")
    table.add_row(f"[link=https://x]a{OSC}\x9b\u202e")
    out = _render(styled(("error:", "bold red"), f" bad{OSC}"), table)
    assert "\x1b[1;31merror:" in out  # vheval's style is still sent
    assert "]0;pwned" in out and "\x1b]0;" not in out and "\x07" not in out
    assert "⟨U+009B⟩" in out and "⟨RLO⟩" in out and "[link=https://x]" in out


def test_safe_console_on_a_pipe_sends_no_escape_at_all() -> None:
    out = _render(styled(("error:", "bold red"), f" {OSC}\x1b[2J"), terminal=False)
    assert not RAW.search(out.replace("\n", ""))


def test_safe_escapes_markup_and_controls() -> None:
    from rich.text import Text

    assert Text.from_markup(safe(f"a[/]b[red]{OSC}")).plain == "a[/]b[red]␛]0;pwned␇"
