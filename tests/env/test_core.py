"""The compiled core (mypyc) and the pure-Python core are one semantics: identical detailed
results on every reference record and on generated programs; a stale build never runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from vheval import _core
from vheval._core import CORE_MODULES, core_status

REPO = Path(__file__).resolve().parents[2]


def _python(args: list[str], *, pure: bool) -> subprocess.Popen[str]:
    env = dict(os.environ, PYTHONHASHSEED="0", PYTHONPATH=str(REPO))
    env.pop(_core.PURE_ENV, None)
    if pure:
        env[_core.PURE_ENV] = "1"
    return subprocess.Popen([sys.executable, *args], cwd=REPO, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _compiled() -> None:
    if core_status()["core"] != "compiled":
        if os.environ.get("CI"):
            pytest.fail(f"CI runs the compiled core, but: {core_status()['why']}")
        pytest.skip(f"the compiled core is not in use ({core_status()['why']})")


def test_ci_runs_the_compiled_core() -> None:
    if not os.environ.get("CI"):
        pytest.skip("only CI requires the compiled core (a machine without a C compiler "
                    "installs the pure-Python one)")
    assert core_status() == {"core": "compiled", "why": "mypyc"}
    import vheval.env.executor

    assert not vheval.env.executor.__file__.endswith(".py")


@pytest.mark.slow
def test_pure_and_compiled_cores_give_identical_detailed_results(shared_vh: Path) -> None:
    """Verdicts, messages, per-step deltas, node ids, warnings and final states of 4,624 runs
    (the 2072 verdict records, 1036 per profile, x 2 id modes, and 240 generated programs x 2
    profiles), in two processes with the same string hash seed (state sets hold strings)."""
    _compiled()
    args = ["-m", "tests.env.core_digest", str(shared_vh)]
    procs = [_python(args, pure=False), _python(args, pure=True)]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-2000:]
        outs.append(json.loads(out))
    compiled, pure = outs
    assert (compiled["core"], pure["core"]) == ("compiled", "pure")
    assert compiled["n"] == pure["n"] > 4000
    assert compiled["sha256"] == pure["sha256"]


def test_core_doctests_run_in_pure_python() -> None:
    """The core modules' doctests (pytest does not collect the ``.py`` of a compiled module)."""
    _compiled()
    files = [m.replace(".", "/") + ".py" for m in CORE_MODULES]
    p = _python(["-m", "pytest", "-q", "-p", "no:cacheprovider", "--doctest-modules",
                 "--rootdir", str(REPO), *files], pure=True)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, out[-2000:] + err[-2000:]
    assert " passed" in out


def test_pure_switch_loads_every_core_module_from_source() -> None:
    code = ("import importlib, json, vheval\nfrom vheval._core import CORE_MODULES, core_status\n"
            "print(json.dumps([core_status()] + "
            "[importlib.import_module(m).__file__ for m in CORE_MODULES]))")
    out, err = _python(["-c", code], pure=True).communicate(timeout=120)
    assert out, err[-2000:]
    status, *files = json.loads(out)
    assert status == {"core": "pure", "why": "VHEVAL_PURE_PYTHON=1"}
    assert len(files) == len(CORE_MODULES)
    assert all(f.endswith(".py") for f in files)


def test_a_source_edited_after_the_build_is_stale(monkeypatch: pytest.MonkeyPatch) -> None:
    """One changed source makes the whole core pure (compiled modules call each other directly,
    so a mix would still run the old code), and the reason names the file and the fix."""
    _compiled()
    real = _core.source_digest
    monkeypatch.setattr(_core, "source_digest",
                        lambda p: "0" * 64 if p.name == "refsets.py" else real(p))
    kind, why = _core._probe()
    assert kind == "stale"
    assert "refsets.py changed after the build" in why and "pip install -e ." in why
    spec = _core._PureFinder().find_spec("vheval.env.refsets")
    assert spec is not None and spec.origin is not None and spec.origin.endswith("refsets.py")
    assert _core._PureFinder().find_spec("vheval.env.goals") is None  # not a core module
