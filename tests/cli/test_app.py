"""The root app: version, help, the error boundary, doctor."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import typer
from typer.testing import CliRunner
from vheval_cli._common import VhevalGroup
from vheval_cli.app import app

from vheval import __version__
from vheval.errors import AdapterError, CheckFailed, ConfigError, DataError, JavaError

runner = CliRunner()


def test_version() -> None:
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert result.stdout.strip() == f"vheval {__version__}"


def test_help_lists_command_groups() -> None:
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for group in ("data", "bench", "doctor"):
        assert group in result.stdout


def test_help_does_not_import_heavy_backends() -> None:
    code = (
        "import sys\n"
        "from typer.testing import CliRunner\n"
        "from vheval_cli.app import app\n"
        "r = CliRunner().invoke(app, ['--help'])\n"
        "assert r.exit_code == 0, r.output\n"
        "print(sorted(m for m in ('torch', 'transformers') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _boom_app(exc: Exception) -> typer.Typer:
    demo = typer.Typer(cls=VhevalGroup)

    @demo.command()
    def boom() -> None:
        raise exc

    @demo.command()
    def other() -> None:
        """A second command so that typer keeps sub-command parsing."""

    return demo


@pytest.mark.parametrize(
    ("exc", "code"),
    [(DataError("bad JSON", path="g.json", line=3, hint="fix the file"), 2),
     (ConfigError("unknown key 'x'", hint="remove it"), 2),
     (AdapterError("checkpoint folder ./ckpt does not exist", hint="train one"), 2),
     (CheckFailed("exec_rate regressed", hint="look at the run"), 1),
     (JavaError("METEOR died", hint="rerun"), 3)],
)
def test_library_errors_become_one_paragraph_and_exit_code(exc: Exception, code: int) -> None:
    result = runner.invoke(_boom_app(exc), ["boom"])
    assert result.exit_code == code
    assert "Traceback" not in result.output
    assert str(exc).splitlines()[0].split(": ")[-1] in result.output
    assert "fix" in result.output


def test_unexpected_exception_is_one_paragraph_and_exit_3(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("VHEVAL_DEBUG", raising=False)
    result = runner.invoke(_boom_app(KeyError("surprise")), ["boom"])
    assert result.exit_code == 3
    assert "Traceback" not in result.output
    assert "internal error" in result.output and "KeyError" in result.output
    assert "VHEVAL_DEBUG=1" in result.output


def test_unexpected_exception_traceback_only_when_debugging(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_DEBUG", "1")
    result = runner.invoke(_boom_app(ValueError("bad")), ["boom"])
    assert result.exit_code == 3 and "Traceback" in result.output


def test_usage_errors_keep_click_exit_2() -> None:
    result = runner.invoke(_boom_app(ValueError("unused")), ["boom", "--no-such-flag"])
    assert result.exit_code == 2 and "internal error" not in result.output


def test_data_error_names_file_and_line() -> None:
    err = DataError("expected an object", path="a/b.json", line=7, hint="re-export")
    assert str(err).startswith("a/b.json:7: expected an object")
    assert err.path == "a/b.json" and err.line == 7


def test_doctor_json_reports_every_check() -> None:
    result = runner.invoke(app, ["doctor", "--json"])
    checks = json.loads(result.stdout)
    names = {c["name"] for c in checks}
    assert {"java", "pycocoevalcap", "SPICE (CoreNLP 3.6.0)", "torch", "transformers",
            "data root", "cache dir"} <= names
    for c in checks:
        assert c["status"] in {"ok", "missing", "optional"}
        if c["status"] != "ok":
            assert c["fix"], f"{c['name']} has no fix command"
    assert result.exit_code == (1 if any(c["status"] == "missing" for c in checks) else 0)


def test_doctor_reports_missing_java(monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval import doctor

    monkeypatch.setattr(doctor.shutil, "which", lambda name: None)
    java = next(c for c in doctor.diagnose() if c.name == "java")
    assert java.status == "missing"
    assert "default-jre-headless" in java.fix


def test_error_text_is_not_read_as_rich_markup() -> None:
    err = ConfigError("bad [bold]name[/bold] in run.toml", hint="pip install 'vheval[models]'")
    result = runner.invoke(_boom_app(err), ["boom"])
    assert "[bold]name[/bold]" in result.output
    assert "vheval[models]" in result.output



def test_a_closed_stdout_pipe_is_not_an_internal_error() -> None:
    """``vheval ... | head``: the reader leaves mid-output; Click's quiet exit, no bug paragraph."""
    result = runner.invoke(_boom_app(BrokenPipeError(32, "Broken pipe")), ["boom"])
    assert result.exit_code == 1
    assert "internal error" not in result.output and "Traceback" not in result.output
