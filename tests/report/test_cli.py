"""``vheval report`` through the Typer app."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner
from vheval_cli.app import app

runner = CliRunner()


def md_unescape(text: str) -> str:
    return text.replace("\\[", "[").replace("\\]", "]")


def test_report_writes_requested_formats(make_run, tmp_path: Path) -> None:
    runs = [make_run("a"), make_run("b", apm="gold", seed=1)]
    out = tmp_path / "out"
    res = runner.invoke(app, ["report", *map(str, runs), "--out", str(out), "--format", "md,csv"])
    assert res.exit_code == 0, res.output
    assert (out / "report.md").is_file() and (out / "tidy.csv").is_file()
    assert not (out / "report.html").exists() and not (out / "tables.tex").exists()
    assert "skipped table3_exec_apm_sum" in res.output


def test_report_usage_errors(make_run, tmp_path: Path) -> None:
    run = make_run("a")
    bad = runner.invoke(app, ["report", str(run), "--out", str(tmp_path / "o"), "--format", "pdf"])
    assert bad.exit_code == 2 and "pdf" in bad.output
    missing = runner.invoke(app, ["report", str(tmp_path / "nope"), "--out", str(tmp_path)])
    assert missing.exit_code == 2


def test_report_malformed_run_exit_2_names_file(make_run, tmp_path: Path) -> None:
    run = make_run("a")
    (run / "scores.json").write_text('{"schema_version": 9}')
    res = runner.invoke(app, ["report", str(run), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "scores.json" in res.output and "schema_version" in res.output


def test_report_from_scores_only(make_run, tmp_path: Path) -> None:
    run = make_run("a")
    out = tmp_path / "o"
    res = runner.invoke(app, ["report", str(run / "scores.json"), "--out", str(out)])
    assert res.exit_code == 0, res.output
    html = (out / "report.html").read_text()
    assert "(scores only)" in html and '<details class="episode"' not in html


def test_report_refuses_mixed_benchmarks_semantics_and_episode_sets(make_run,
                                                                    tmp_path: Path) -> None:
    demo = make_run("demo-run")
    cases = {"benchmarks": make_run("vh7-run", benchmark="vh7", seed=1),
             "semantics profiles": make_run("cur", semantics="vh-current", seed=2),
             "episode sets": make_run("short", episodes_per_env=2, seed=3)}
    for what, other in cases.items():
        res = runner.invoke(app, ["report", str(demo), str(other), "--out",
                                  str(tmp_path / what)])
        assert res.exit_code == 2, res.output
        text = " ".join(res.output.split())
        assert f"different {what}" in text and "demo-run" in text and other.name in text
        assert "--separate" in text
        assert not (tmp_path / what).exists()


def test_report_separate_gives_each_benchmark_its_tables(make_run, tmp_path: Path) -> None:
    runs = [make_run("d1"), make_run("d2", apm="gold", seed=1),
            make_run("v1", benchmark="vh7", seed=2)]
    out = tmp_path / "o"
    res = runner.invoke(app, ["report", *map(str, runs), "--out", str(out), "--format",
                              "md,csv", "--separate"])
    assert res.exit_code == 0, res.output
    demo_md = (out / "demo-vh-dataset" / "report.md").read_text()
    vh7_md = (out / "vh7-vh-dataset" / "report.md").read_text()
    assert "gold [reference]" in md_unescape(demo_md) and "gold [reference]" not in md_unescape(vh7_md)
    assert not (out / "report.md").exists()
