"""``vheval tables --grid``: expansion, reuse (never a cell twice), outputs and manifest.

Most tests replace the pipeline by a recording runner that writes synthetic run directories
(and, like the pipeline, returns a finished run without new records); the last one runs the
real ``vheval.pipeline.run`` on the embedded demo.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

from vheval.errors import ConfigError
from vheval.pipeline import RunConfig
from vheval.report.grid import expand_grid, load_grid, run_grid

from .conftest import build_run

GRID = """
name = "t"
[grid]
sum = ["oracle", "blip"]
apm = ["retrieval", "gold"]
objective = ["il", "reinforce"]
envs = ["env1", "env2"]
decoding_seeds = [0, 1]
[run]
benchmark = "demo"
"""


@dataclass(frozen=True)
class Outcome:
    run_dir: Path
    n_new: int


class Recorder:
    """Writes a synthetic run dir per config unless it exists; remembers calls and writes."""

    def __init__(self) -> None:
        self.calls: list[RunConfig] = []
        self.written: list[Path] = []

    def __call__(self, cfg: RunConfig) -> Outcome:
        self.calls.append(cfg)
        out = cfg.run_dir()
        if (out / "scores.json").is_file():
            return Outcome(out, 0)
        build_run(out.parent, out.name, sum=cfg.sum, apm=cfg.apm, objective=cfg.objective,
                  regime=cfg.regime, envs=cfg.envs or ("env1",), seeds=cfg.seeds,
                  seed=len(self.calls))
        self.written.append(out)
        return Outcome(out, 2 * len(cfg.seeds))


def _grid(tmp_path: Path, text: str = GRID) -> Path:
    path = tmp_path / "grid.toml"
    path.write_text(text)
    return path


def test_expansion(tmp_path: Path) -> None:
    spec = load_grid(_grid(tmp_path))
    configs = expand_grid(spec, tmp_path / "runs")
    assert len(configs) == 8
    assert {(c.sum, c.apm, c.objective) for c in configs} == {
        (s, a, o) for s in ("oracle", "blip") for a in ("retrieval", "gold")
        for o in ("il", "reinforce")}
    assert all(c.envs == ("env1", "env2") and c.seeds == (0, 1) for c in configs)
    assert len({c.run_dir() for c in configs}) == 8


def test_never_runs_a_cell_twice(tmp_path: Path) -> None:
    grid = _grid(tmp_path, GRID.replace('apm = ["retrieval", "gold"]',
                                        'apm = ["retrieval", "gold"]\nregime = ["fine-tuned"]'))
    rec = Recorder()
    first = run_grid(grid, tmp_path / "out", runner=rec)
    assert len(rec.calls) == len(rec.written) == 8 and first.n_reused == 0
    second = run_grid(grid, tmp_path / "out", runner=rec)
    assert len(rec.written) == 8 and second.n_reused == 8
    assert [c.run_dir for c in first.cells] == [c.run_dir for c in second.cells]
    out = tmp_path / "out"
    for name in ("tables.tex", "report.md", "tidy.csv", "report.html", "grid_manifest.json",
                 "tables/table1_env_blocks.tex", "tables/table3_exec_apm_sum.tex"):
        assert (out / name).is_file(), name
    manifest = json.loads((out / "grid_manifest.json").read_text())
    assert len(manifest["cells"]) == 8 and all(c["reused"] for c in manifest["cells"])
    assert manifest["cells"][0]["run_dir"].startswith("runs/")
    assert "table3_exec_apm_sum" in manifest["tables"]
    # only gold / retrieval APMs: no trained APM, so no regime comparison
    assert "table5_regimes_exec" in {s["table"] for s in manifest["skipped"]}


def test_cells_pair_a_checkpoint_with_its_objective(tmp_path: Path) -> None:
    grid = _grid(tmp_path, GRID.replace('objective = ["il", "reinforce"]', "") + """
[[cells]]
apm = "bart=ckpt/apm-bart-reinforce"
objective = "reinforce"
[[cells]]
sum = ["blip=ckpt/sum-blip"]
apm = "bart=ckpt/apm-bart-il"
""")
    configs = expand_grid(load_grid(grid), tmp_path / "runs")
    got = {(c.sum, c.apm, c.objective) for c in configs}
    assert len(configs) == 4 + 2 + 1
    assert ("oracle", "bart=ckpt/apm-bart-reinforce", "reinforce") in got
    assert ("blip", "bart=ckpt/apm-bart-reinforce", "reinforce") in got
    # a cell that sets no objective leaves it to the checkpoint's training card (None here)
    assert ("blip=ckpt/sum-blip", "bart=ckpt/apm-bart-il", None) in got
    assert not any(a.endswith("reinforce") and o == "il" for _, a, o in got)
    with pytest.raises(ConfigError, match=r"cells\[0\] has unknown key"):
        load_grid(_grid(tmp_path, GRID + "[[cells]]\napm = 'x'\nseeds = [1]\n"))


def test_repeated_axis_value_is_an_error(tmp_path: Path) -> None:
    grid = _grid(tmp_path, GRID.replace('sum = ["oracle", "blip"]', 'sum = ["oracle", "oracle"]'))
    with pytest.raises(ConfigError, match="twice"):
        run_grid(grid, tmp_path / "out", runner=Recorder())


def test_bad_grids(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="unknown \\[grid\\] key"):
        load_grid(_grid(tmp_path, GRID.replace("seeds", "seedz")))
    with pytest.raises(ConfigError, match="unknown setting"):
        expand_grid(load_grid(_grid(tmp_path, GRID + "nope = 1\n")), tmp_path)
    with pytest.raises(ConfigError, match="may not set"):
        load_grid(_grid(tmp_path, GRID + 'sum = "x"\n'))
    with pytest.raises(ConfigError, match="does not exist"):
        load_grid(tmp_path / "missing.toml")


def test_demo_grid_file_expands(repo_root: Path) -> None:
    spec = load_grid(repo_root / "reports" / "demo_grid.toml")
    configs = expand_grid(spec, spec.runs_dir or repo_root / "runs")
    assert {"retrieval", "gold"} <= {c.apm for c in configs}
    assert all(c.benchmark == "demo" and len(c.envs or ()) == 7 for c in configs)
    # labels are read from each checkpoint's training card, so none can be mislabelled
    assert all(c.objective is None and c.regime is None for c in configs)
    for c in configs:  # bundled checkpoints named by the grid exist
        for spec in (c.sum, c.apm):
            if "=bundled:" in spec:
                name = spec.split("=bundled:", 1)[1]
                assert (repo_root / "checkpoints" / name).is_dir(), spec


def test_seeds_is_ambiguous_in_a_grid(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="ambiguous") as info:
        load_grid(_grid(tmp_path, GRID.replace("decoding_seeds", "seeds")))
    assert "seed-*" in (info.value.hint or "") and "decoding_seeds" in (info.value.hint or "")


def _trial(root: Path, n: int, seed: int | None = None) -> None:
    folder = root / f"seed-{n}"
    folder.mkdir(parents=True)
    (folder / "training_card.json").write_text(json.dumps({"seed": n if seed is None else seed}))


def test_trials_glob_expands_to_one_cell_per_trial(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    for n in (2, 0, 1):
        _trial(tmp_path / "ck" / "il", n)
    grid = _grid(tmp_path, GRID.replace('apm = ["retrieval", "gold"]',
                                        'apm = ["retrieval", "bart=ck/il/seed-*"]')
                 .replace('objective = ["il", "reinforce"]',
                          'objective = ["il"]\nregime = ["fine-tuned"]'))
    configs = expand_grid(load_grid(grid), tmp_path / "runs")
    assert [c.apm for c in configs if c.apm != "retrieval"] == [
        f"bart=ck/il/seed-{n}" for n in (0, 1, 2)] * 2  # per SUM, trials in seed order
    rec = Recorder()
    result = run_grid(grid, tmp_path / "out", formats=["md", "csv"], runner=rec)
    assert len(result.cells) == 8
    md = (tmp_path / "out" / "report.md").read_text()
    assert "bart (il)" in md and "seed-" not in md.split("|", 1)[1].split("Values")[0]
    assert "n = 3 trials per configuration" in md


def test_trials_glob_errors(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.report.grid import expand_trials

    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError, match="matches no trial folder"):
        expand_trials("bart=none/seed-*", "g.toml")
    _trial(tmp_path / "ck", 0, seed=5)
    with pytest.raises(ConfigError, match="seed 5, not 0"):
        expand_trials("bart=ck/seed-*", "g.toml")
    with pytest.raises(ConfigError, match="only a final"):
        expand_trials("bart=c*/x", "g.toml")


def test_cli_tables_bad_grid_exit_2(tmp_path: Path) -> None:
    out = CliRunner().invoke(app, ["tables", "--grid", str(tmp_path / "x.toml"), "--out",
                                   str(tmp_path / "o")])
    assert out.exit_code == 2


def _demo_missing() -> str | None:
    from vheval.errors import VhevalError

    try:
        from vheval.data import load_benchmark

        load_benchmark("demo")
    except (ImportError, VhevalError) as exc:
        return f"embedded demo benchmark not available yet: {exc}"
    return None


@pytest.mark.skipif(_demo_missing() is not None, reason=str(_demo_missing()))
def test_real_pipeline_grid_on_demo(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The real ``vheval.pipeline.run`` behind the grid; the rerun reuses every cell."""
    from vheval.report.compare import compare_runs

    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    grid = _grid(tmp_path, """
runs_dir = "out/runs"
[grid]
sum = ["oracle"]
apm = ["retrieval", "gold"]
decoding_seeds = [0]
[run]
benchmark = "demo"
limit = 4
metrics = ["Bleu_1", "Bleu_4", "ROUGE_L", "CIDEr"]
progress = false
""")
    first = run_grid(grid, tmp_path / "out", formats=["md", "csv", "html"])
    assert first.n_reused == 0 and len(first.cells) == 2
    sessions = [len(json.loads((c.run_dir / "manifest.json").read_text())["sessions"])
                for c in first.cells]
    second = run_grid(grid, tmp_path / "out", formats=["md"])
    assert second.n_reused == 2
    assert sessions == [len(json.loads((c.run_dir / "manifest.json").read_text())["sessions"])
                        for c in second.cells]  # not run (nor scored) again
    # another --out, and a new commit since the runs were made: the reused runs stay read-only
    before = {c.run_dir: (c.run_dir / "manifest.json").read_bytes() for c in first.cells}
    monkeypatch.setattr("vheval.pipeline.runner.git_commit", lambda *a, **k: "f" * 40)
    third = run_grid(grid, tmp_path / "elsewhere", formats=["md"])
    assert third.n_reused == 2
    assert {d: (d / "manifest.json").read_bytes() for d in before} == before
    gold = next(c.run_dir for c in first.cells if c.config.apm == "gold")
    same = compare_runs(gold, gold)
    assert same.rows and all(r.verdict == "same" and r.delta == 0 for r in same.rows
                             if r.delta is not None)
    assert "Per-environment results" in (tmp_path / "out" / "report.md").read_text()
