"""Prompt templates: rendering, digests, few-shot picking, user files, declared inputs."""

from __future__ import annotations

from pathlib import Path

import pytest

from vheval.errors import ConfigError
from vheval.models.llm.prompts import (
    TEMPLATES,
    get_template,
    pick_examples,
    render_messages,
    template_inputs,
)
from vheval.models.types import ActionRequest


def _demo_train() -> list:
    from vheval.data import load_benchmark
    from vheval.pipeline.selection import training_episodes

    return training_episodes(load_benchmark("demo"))


REQ = ActionRequest("e1", "env1", "Wash cup", "Clean the cup.", "I am in the kitchen.")


def test_paper_setting_holds_task_and_summary() -> None:
    msgs = render_messages(TEMPLATES["vh-program"], REQ)
    assert [m["role"] for m in msgs] == ["system", "user"]
    assert "[PUTIN] <object1> (N) <object2> (N)" in msgs[0]["content"]
    assert "Task: Wash cup" in msgs[1]["content"] and "I am in the kitchen." in msgs[1]["content"]
    step = render_messages(TEMPLATES["vh-program"],
                           ActionRequest("e1", "env1", "Wash cup", "", "s",
                                         ("[WALK] <kitchen> (1)",), "next_step"))
    assert "[WALK] <kitchen> (1)" in step[-1]["content"] and "[END]" in step[-1]["content"]


def test_few_shot_examples_come_from_train_fixed_by_seed() -> None:
    train = _demo_train()
    a, b = pick_examples(train, 3, 0), pick_examples(list(reversed(train)), 3, 0)
    assert a == b and a != pick_examples(train, 3, 1)
    titles = {ep.task_title for ep in train}
    assert all(ex.task_title in titles for ex in a)
    assert all("." not in ex.program.split("(")[1].split(")")[0] for ex in a)  # (1), not (1.47)
    msgs = render_messages(TEMPLATES["vh-fewshot"], REQ, a)
    assert [m["role"] for m in msgs] == ["system"] + ["user", "assistant"] * 3 + ["user"]
    with pytest.raises(ConfigError, match="training episodes"):
        pick_examples(train, len(train) + 1, 0)


def test_digest_changes_with_the_text_and_inputs_follow_the_variables(tmp_path: Path) -> None:
    base = TEMPLATES["vh-program"]
    assert base.digest() != TEMPLATES["vh-json"].digest()
    assert base.digest() == get_template("vh-program").digest()
    assert template_inputs(base) == {"mode", "task", "summary", "history"}
    assert "training" in template_inputs(base.with_shots(2))
    f = tmp_path / "mine.toml"
    f.write_text('name = "mine"\nversion = 3\nreply_format = "vh-lines"\n'
                 'user = "Do {{ task_title }} with {{ objects | join(\', \') }}"\n')
    mine = get_template(str(f))
    assert (mine.name, mine.version, mine.source) == ("mine", 3, str(f))
    assert template_inputs(mine) == {"mode", "task", "state"}
    graph = {"nodes": [{"id": 1, "class_name": "cup"}, {"id": 2, "class_name": "sink"}]}
    req = ActionRequest("e", "env1", "Wash", "", "", graph=graph)
    assert render_messages(mine, req)[-1]["content"] == "Do Wash with cup, sink"


@pytest.mark.parametrize("body, match", [
    ('name = "x"\nversion = 1\nreply_format = "vh-lines"\nuser = "{{ nope }}"\n', "unknown variable"),
    ('name = "x"\nversion = 1\nreply_format = "vh-lines"\nuser = "{% if %}"\n', "syntax error"),
    ('name = "x"\nversion = 1\nreply_format = "xml"\nuser = "hi"\n', "reply_format"),
    ('name = "x"\nuser = "hi"\n', "missing key"),
    ('name = "x"\nversion = 1\nreply_format = "vh-lines"\nuser = "hi"\ncolor = 1\n', "unknown key"),
    ('name = "x"\nversion = 1\nreply_format = "vh-lines"\nuser = "{{ task_title.__class__ }}"\n',
     None),
])
def test_bad_template_files_are_config_errors(tmp_path: Path, body: str, match: str | None) -> None:
    f = tmp_path / "t.toml"
    f.write_text(body)
    if match is None:  # the sandbox refuses attribute tricks at render time
        with pytest.raises(Exception, match="unsafe|not safely|access"):
            render_messages(get_template(str(f)), REQ)
        return
    with pytest.raises(ConfigError, match=match):
        get_template(str(f))


def test_unknown_name_and_missing_file() -> None:
    with pytest.raises(ConfigError, match="unknown prompt"):
        get_template("nope")
    with pytest.raises(ConfigError, match="does not exist"):
        get_template("/nonexistent/t.toml")
