"""``vheval doctor``: what is present, what is missing, and the command that fixes each."""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import subprocess
from dataclasses import asdict, dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Literal

from vheval.paths import cache_dir, data_root, demo_root

__all__ = ["Check", "as_json", "diagnose"]

Status = Literal["ok", "missing", "optional"]

@dataclass(frozen=True, slots=True)
class Check:
    """One line of the doctor's report."""

    name: str
    """What was checked (``java``, ``torch``...)."""
    status: Status
    """``ok``; ``missing`` (something a default job needs); ``optional`` (an extra is absent)."""
    detail: str
    """Version, path or what was found."""
    fix: str = ""
    """The command that fixes it (empty when ok)."""


def _pkg_version(dist: str) -> str | None:
    try:
        return version(dist)
    except PackageNotFoundError:
        return None


def _java() -> Check:
    java = shutil.which("java")
    if java is None:
        return Check("java", "missing", "no `java` on PATH (needed by METEOR, the PTB tokenizer, SPICE)",
                     "./scripts/ensure-java.sh  (apt-get install -y default-jre-headless)")
    try:
        out = subprocess.run([java, "-version"], capture_output=True, text=True, timeout=20,
                             check=False)
        text = out.stderr or out.stdout
        m = re.search(r'version "([^"]+)"', text)
        ver = m.group(1) if m else text.strip().splitlines()[0]
    except (OSError, subprocess.TimeoutExpired) as exc:
        return Check("java", "missing", f"{java} did not answer: {exc}",
                     "apt-get install -y default-jre-headless")
    return Check("java", "ok", f"{ver} ({java})")


def _coco_jars() -> list[Check]:
    spec = importlib.util.find_spec("pycocoevalcap")
    if spec is None or not spec.submodule_search_locations:
        return [Check("pycocoevalcap", "missing", "not installed", "pip install pycocoevalcap==1.2")]
    root = Path(next(iter(spec.submodule_search_locations)))
    checks = [Check("pycocoevalcap", "ok", f"{_pkg_version('pycocoevalcap')} ({root})")]
    for rel in ("tokenizer/stanford-corenlp-3.4.1.jar", "meteor/meteor-1.5.jar",
                "meteor/data/paraphrase-en.gz", "spice/spice-1.0.jar"):
        path = root / rel
        checks.append(Check(f"jar {path.name}", "ok" if path.exists() else "missing", str(path),
                            "" if path.exists() else "pip install --force-reinstall pycocoevalcap==1.2"))
    return checks


def _corenlp() -> Check:
    from vheval.metrics.spice import corenlp_dir, spice_unavailable_reason

    reason = spice_unavailable_reason()
    if reason is None:
        return Check("SPICE (CoreNLP 3.6.0)", "ok", str(corenlp_dir()))
    return Check("SPICE (CoreNLP 3.6.0)", "optional",
                 f"{reason.split('. ')[0]}: SPICE is reported as unavailable (n/a)",
                 "vheval setup spice  (or export VHEVAL_CORENLP_DIR=/dir/with/the/jars)")


def _extra(module: str, dist: str) -> Check:
    found = importlib.util.find_spec(module) is not None  # no import: keeps doctor fast
    if found:
        return Check(dist, "ok", _pkg_version(dist) or "present")
    return Check(dist, "optional", "not installed (needed for neural SUM/APM and training)",
                 "pip install 'vheval[models]'  (pins torch==2.13.0, the CPU build)")


def _ray() -> Check:
    """The optional distributed backend (``--backend ray``); found without importing Ray."""
    if importlib.util.find_spec("ray") is not None:
        return Check("ray", "ok", f"{_pkg_version('ray') or 'present'} (--backend ray)")
    return Check("ray", "optional", "not installed (needed only for --backend ray)",
                 "pip install 'vheval[ray]'")


def _core() -> Check:
    """Which interpreter core runs (``vheval._core``): compiled, or pure Python and why."""
    from vheval._core import PURE_ENV, core_status

    st = core_status()
    if st["core"] == "compiled":
        return Check("interpreter core", "ok", "compiled (mypyc)")
    fix = ("" if PURE_ENV in st["why"] else
           "./scripts/ensure-cc.sh && pip install -e .  (a C compiler and the Python headers)")
    return Check("interpreter core", "optional",
                 f"pure Python: {st['why']} (same results, slower)", fix)


def _data(explicit: str | Path | None) -> list[Check]:
    root = data_root(explicit, must_exist=False)  # reported below, never raised
    demo = demo_root()
    checks = [Check("demo benchmark", "ok" if demo.is_dir() else "missing", str(demo),
                    "" if demo.is_dir() else "reinstall vheval from a source checkout")]
    if root.exists():
        checks.append(Check("data root", "ok", str(root)))
    elif explicit is not None or os.environ.get("VHEVAL_DATA"):
        # the user named it (--data or $VHEVAL_DATA): a wrong path is a failed check, as every
        # other command refuses it (exit 2), never an optional one
        named = "--data" if explicit is not None else "$VHEVAL_DATA"
        checks.append(Check("data root", "missing", f"{named} {root} does not exist",
                            "check the path, or fetch the data there: vheval data fetch "
                            f"--data {root}"))
    else:
        checks.append(Check("data root", "optional", f"{root} does not exist (only the demo runs)",
                            f"vheval data fetch --data {root}  (or --data PATH / $VHEVAL_DATA)"))
    return checks


def diagnose(data: str | Path | None = None) -> list[Check]:
    """Run every check. Never raises: problems are reported as checks."""
    checks = [_java(), *_coco_jars(), _corenlp()]
    checks += [_extra("torch", "torch"), _extra("transformers", "transformers"),
               _extra("safetensors", "safetensors"), _extra("tokenizers", "tokenizers")]
    checks.append(_ray())
    checks.append(_core())
    checks += _data(data)
    checks.append(Check("cache dir", "ok", str(cache_dir())))
    return checks


def as_json(checks: list[Check]) -> list[dict[str, str]]:
    """Checks as plain dicts (for ``--json``)."""
    return [asdict(c) for c in checks]
