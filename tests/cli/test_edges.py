"""CLI option edges (issue 10): finite floats, bounded seeds, truthful help, one data-root rule."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

from vheval.pipeline.config import RunConfig

runner = CliRunner()


def _flat(text: str) -> str:
    """Help/error text with rich's box drawing and line breaks removed."""
    return re.sub(r"\s+", " ", re.sub(r"[│╭╮╰╯─]", " ", text))


@pytest.fixture(autouse=True)
def _own_dirs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("VHEVAL_BENCHMARKS", str(tmp_path / "benchmarks"))
    monkeypatch.delenv("VHEVAL_DATA", raising=False)


# --- floats: NaN and infinity are usage errors --------------------------------------------------

FLOAT_CASES = [
    ["compare", "a", "b", "--tolerance", "{v}"],
    ["compare", "a", "b", "--alpha", "{v}"],
    ["train", "apm", "--arch", "bart", "--out", "{out}", "--lr", "{v}"],
    ["train", "apm", "--arch", "bart", "--out", "{out}", "--il-weight", "{v}"],
    ["train", "apm", "--arch", "bart", "--out", "{out}", "--label-smoothing", "{v}"],
    ["train", "sum", "--arch", "blip", "--out", "{out}", "--lr", "{v}"],
    ["train", "sum", "--arch", "blip", "--out", "{out}", "--label-smoothing", "{v}"],
    ["data", "fetch", "--data", "{out}", "--timeout", "{v}"],
]


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "NaN", "Infinity"])
@pytest.mark.parametrize("args", FLOAT_CASES, ids=lambda a: " ".join(a[:2] + a[-2:-1]))
def test_every_float_option_rejects_nan_and_infinity(args: list[str], value: str,
                                                     tmp_path: Path) -> None:
    out = tmp_path / "out"
    argv = [a.format(v=value, out=out) for a in args]
    result = runner.invoke(app, argv)
    assert result.exit_code == 2, (argv, result.output)
    assert "finite number" in _flat(result.output)
    assert "Traceback" not in result.output
    assert not out.exists()


def test_float_ranges(tmp_path: Path) -> None:
    for argv, needle in [
        (["compare", "a", "b", "--tolerance", "-0.1"], ">= 0"),
        (["compare", "a", "b", "--alpha", "0"], "> 0"),
        (["compare", "a", "b", "--alpha", "1"], "< 1"),
        (["data", "fetch", "--data", str(tmp_path / "x"), "--timeout", "0"], "> 0"),
    ]:
        result = runner.invoke(app, argv)
        assert result.exit_code == 2 and needle in _flat(result.output), (argv, result.output)


@pytest.mark.parametrize("text", ["limit = nan", "limit = inf", "seeds = [0, nan]",
                                  "batch_size = -inf"])
def test_toml_nan_and_infinity_are_config_errors(text: str, tmp_path: Path) -> None:
    toml = tmp_path / "run.toml"
    toml.write_text(text + "\n")
    result = runner.invoke(app, ["run", "--config", str(toml), "--output",
                                 str(tmp_path / "run"), "--no-progress"])
    assert result.exit_code == 2, result.output
    flat = _flat(result.output)
    assert "NaN and infinity are not allowed" in flat and "run.toml" in flat
    assert not (tmp_path / "run").exists()


# --- seeds ----------------------------------------------------------------------------------


@pytest.mark.parametrize(("seeds", "needle"), [
    ("4294967296", "2**32"), ("1000000000000000000000", "2**32"), ("-1", "2**32"),
    (",".join(str(i) for i in range(1001)), "at most 1000 seeds"),
])
def test_run_seeds_are_bounded(seeds: str, needle: str, tmp_path: Path) -> None:
    result = runner.invoke(app, ["run", "--sum", "oracle", "--apm", "gold", "--seeds", seeds,
                                 "--output", str(tmp_path / "run"), "--no-progress"])
    assert result.exit_code == 2, result.output[-500:]
    assert needle in _flat(result.output)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("argv", [
    ["compare", "a", "b", "--seed", "4294967296"],
    ["train", "apm", "--arch", "bart", "--out", "{out}", "--seed", "-1"],
    ["data", "build", "--benchmark", "vh7", "--seed", "99999999999999999999"],
])
def test_single_seed_options_are_bounded(argv: list[str], tmp_path: Path) -> None:
    argv = [a.format(out=tmp_path / "out") for a in argv]
    result = runner.invoke(app, argv)
    assert result.exit_code == 2, result.output
    assert "2**32" in _flat(result.output)


def test_largest_seed_is_accepted() -> None:
    cfg = RunConfig.from_mapping({"seeds": f"0,{2**32 - 1}"})
    assert cfg.seeds == (0, 2**32 - 1)


# --- help -----------------------------------------------------------------------------------


def _help(*command: str) -> str:
    result = CliRunner().invoke(app, [*command, "--help"], env={"COLUMNS": "300"})
    assert result.exit_code == 0, result.output
    return _flat(result.output)


def test_flags_show_no_value_type_and_reject_one(tmp_path: Path) -> None:
    text = _help("run")
    assert "<bool>" not in text
    for flag in ("--no-cache", "--allow-pickle", "--trust-remote-code", "--no-progress"):
        assert flag in text
    result = runner.invoke(app, ["run", "--no-cache", "true", "--output", str(tmp_path / "r")])
    assert result.exit_code == 2 and not (tmp_path / "r").exists()
    assert "<bool>" not in _help("train", "apm") and "<bool>" not in _help("compare")


def test_run_help_states_the_real_defaults() -> None:
    text = _help("run")
    defaults = RunConfig()
    for option, value in [
        ("--benchmark", defaults.benchmark), ("--split", defaults.split),
        ("--eval-set", defaults.eval_set), ("--sum", defaults.sum), ("--apm", defaults.apm),
        ("--mode", defaults.mode), ("--view", defaults.view),
        ("--seeds", ",".join(map(str, defaults.seeds))),
        ("--batch-size", str(defaults.batch_size)), ("--num-beams", str(defaults.num_beams)),
        ("--device", defaults.device), ("--max-steps", str(defaults.max_steps)),
        ("--semantics", defaults.semantics),
    ]:
        shown = re.search(re.escape(option) + r" <\w+> .*?\[default: \((.*?)\)\]", text)
        assert shown is not None, option
        assert shown.group(1) == value, (option, shown.group(1), value)


@pytest.mark.java
def test_semantics_is_settable_on_run_and_recorded(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", "--sum", "oracle", "--apm", "gold", "--limit", "1",
                                 "--metrics", "Bleu_1", "--semantics", "vh-current",
                                 "--output", str(out), "--no-progress"])
    assert result.exit_code == 0, result.output
    assert json.loads((out / "manifest.json").read_text())["config"]["semantics"] == "vh-current"
    bad = runner.invoke(app, ["run", "--semantics", "vh-bogus", "--output", str(tmp_path / "b")])
    assert bad.exit_code == 2 and "unknown semantics" in _flat(bad.output)


# --- one data-root rule -----------------------------------------------------------------------


@pytest.mark.parametrize("argv", [
    ["run", "--data", "{missing}"],
    ["run", "--benchmark", "vh7", "--data", "{missing}"],
    ["data", "info", "--data", "{missing}"],
    ["data", "build", "--benchmark", "vh7", "--data", "{missing}"],
    ["bench", "interpreter", "--data", "{missing}"],
    ["bench", "metrics", "--data", "{missing}"],
    ["train", "apm", "--arch", "bart", "--out", "{out}", "--data", "{missing}"],
])
def test_a_missing_data_root_is_exit_2_naming_it(argv: list[str], tmp_path: Path) -> None:
    missing = tmp_path / "no" / "such" / "root"
    out = tmp_path / "out"
    argv = [a.format(missing=missing, out=out) for a in argv]
    if argv[0] == "run":
        argv += ["--output", str(out), "--no-progress"]
    result = runner.invoke(app, argv)
    flat = _flat(result.output)
    assert result.exit_code == 2, (argv, result.output)
    assert "data root not found" in flat and str(missing) in flat, flat
    assert "has not been built" not in flat and "Traceback" not in result.output
    assert not out.exists()


def test_a_missing_vheval_data_is_exit_2(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_DATA", str(tmp_path / "gone"))
    result = runner.invoke(app, ["data", "info"])
    assert result.exit_code == 2 and "VHEVAL_DATA" in _flat(result.output)


def test_the_demo_refuses_an_existing_data_root(tmp_path: Path) -> None:
    result = runner.invoke(app, ["run", "--data", str(tmp_path), "--output",
                                 str(tmp_path / "run"), "--no-progress"])
    assert result.exit_code == 2 and "reads no data root" in _flat(result.output)
    assert not (tmp_path / "run").exists()


def test_bench_commands_share_the_default_root(monkeypatch: pytest.MonkeyPatch,
                                               tmp_path: Path) -> None:
    """Without --data, bench interpreter and bench metrics find the same root (here
    $VHEVAL_DATA pointing at a folder with a ``virtualhome/`` inside)."""
    from vheval.bench.interpreter import VERDICT_FILES, find_data_root
    from vheval.bench.metrics import load_program_texts

    inner = tmp_path / "shared" / "virtualhome"
    (inner / "programs_processed_x" / "executable_programs" / "s").mkdir(parents=True)
    (inner / "programs_processed_x" / "executable_programs" / "s" / "p.txt").write_text("Walk\n")
    (inner / VERDICT_FILES["vh-dataset"]).write_text("")
    monkeypatch.setenv("VHEVAL_DATA", str(tmp_path / "shared"))
    assert find_data_root() == inner.resolve()
    ((member, text),) = load_program_texts()
    assert member.endswith("executable_programs/s/p.txt") and text == "Walk\n"


def test_run_refuses_an_output_holding_a_users_scores(tmp_path: Path) -> None:
    out = tmp_path / "results"
    out.mkdir()
    (out / "scores.json").write_text('{"my": 1}')
    result = runner.invoke(app, ["run", "--sum", "oracle", "--apm", "gold", "--limit", "1",
                                 "--output", str(out), "--no-progress"])
    assert result.exit_code == 2, result.output
    assert "scores.json" in _flat(result.output)
    assert (out / "scores.json").read_text() == '{"my": 1}'
    assert sorted(p.name for p in out.iterdir()) == ["scores.json"]


@pytest.mark.parametrize(("args", "needle"), [
    (["--benchmark", "vh9"], "unknown benchmark 'vh9'"),
    (["--apm", "bart=bundled:apm-bart-ilx"], "no bundled checkpoint 'apm-bart-ilx'"),
    (["--apm", "bart=./ckpt/none"], "does not exist"),
    (["--sum", "oracle", "--apm", "gold", "--device", "cuda"], "cuda"),
])
def test_run_input_errors_are_exit_2(args: list[str], needle: str, tmp_path: Path) -> None:
    import importlib.util

    if "cuda" in args and importlib.util.find_spec("torch") is not None:
        import torch

        if torch.cuda.is_available():
            pytest.skip("CUDA is available here")
    out = tmp_path / "run"
    result = runner.invoke(app, ["run", *args, "--output", str(out), "--no-progress"])
    flat = _flat(result.output)
    assert result.exit_code == 2, result.output
    assert needle in flat and "Traceback" not in result.output and "hf download" not in flat
    assert not out.exists()


def test_fetch_never_targets_the_shared_fallback(monkeypatch: pytest.MonkeyPatch,
                                                 tmp_path: Path) -> None:
    from vheval import paths

    monkeypatch.setattr(paths, "user_data_dir", lambda name: str(tmp_path / "user"))
    shared = tmp_path / "shared" / "virtualhome"
    shared.mkdir(parents=True)
    monkeypatch.setattr(paths, "SHARED_DATA", shared)
    assert paths.data_root() == shared  # reading falls back to the shared data...
    assert paths.download_root() == tmp_path / "user"  # ...downloading never writes there
    (tmp_path / "user" / "benchmarks").mkdir(parents=True)
    assert paths.data_root() == shared  # built benchmarks alone are not data
    (tmp_path / "user" / "example_graphs").mkdir()
    assert paths.data_root() == tmp_path / "user"
