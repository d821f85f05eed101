"""The peer: eai-eval 1.0.5 itself, run in a child process on EAI's own layout.

eai-eval ships its own ``virtualhome_eval`` package, which differs from ``virtualhome-eval``
0.1.1 (the interpreter's peer), so it is installed apart, without its declared dependencies
(``make install-test``: ``pip install --no-deps --target .venv/peers/eai-eval eai-eval==1.0.5``;
its action-sequencing path imports only numpy), and put first on the child's ``PYTHONPATH``.
``$VHEVAL_EAI_EVAL`` names another install folder.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from vheval.errors import ConfigError

__all__ = ["EAI_PACKAGE", "PeerRun", "eai_eval_path", "run_eai_eval"]

EAI_PACKAGE = "eai-eval==1.0.5"
_DRIVER = Path(__file__).resolve().parent / "peer_driver.py"


def eai_eval_path() -> Path | None:
    """The folder holding eai-eval's ``virtualhome_eval`` (None when not installed)."""
    env = os.environ.get("VHEVAL_EAI_EVAL")
    candidates = [Path(env)] if env else [Path(sys.prefix) / "peers" / "eai-eval"]
    for c in candidates:
        if (c / "virtualhome_eval" / "evaluation" / "action_sequencing").is_dir():
            return c
    return None


def require_eai_eval() -> Path:
    """The install folder, or a ConfigError with the install command."""
    path = eai_eval_path()
    if path is None:
        raise ConfigError(
            "eai-eval 1.0.5 is not installed where vheval looks for it "
            f"({os.environ.get('VHEVAL_EAI_EVAL') or Path(sys.prefix) / 'peers' / 'eai-eval'})",
            hint=f"pip install --no-deps --target {Path(sys.prefix) / 'peers' / 'eai-eval'} "
            f"'{EAI_PACKAGE}' (or `make install-test`), or set VHEVAL_EAI_EVAL",
        )
    return path


@dataclass(frozen=True, slots=True)
class PeerRun:
    """One eai-eval run: where it wrote, how it ended, what it cost."""

    output_dir: Path
    returncode: int
    stderr_tail: str
    wall_s: float
    cpu_s: float
    peak_rss_mb: float


def run_eai_eval(mode: str, llm_response_path: Path | None, output_dir: Path, *,
                 hash_seed: str | None = "0", timeout_s: float | None = None,
                 log_dir: Path | None = None) -> PeerRun:
    """Run eai-eval's ``evaluate`` or ``prompts`` path in a child; logs go to a temp folder.

    ``llm_response_path`` is EAI's ``--llm-response-path`` (the folder holding
    ``virtualhome/action_sequencing/<model>_outputs.json``). Its log (``logs/*.log``) is kept
    in ``log_dir`` when given, else deleted.
    """
    import resource
    import time

    path = require_eai_eval()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(path), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    if hash_seed is not None:
        env["PYTHONHASHSEED"] = hash_seed
    logs = str(log_dir) if log_dir is not None else tempfile.mkdtemp(prefix="vheval-eai-eval-")
    Path(logs).mkdir(parents=True, exist_ok=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            [sys.executable, str(_DRIVER), mode, str(llm_response_path or ""),
             str(output_dir.resolve())],
            cwd=logs, env=env, capture_output=True, text=True, timeout=timeout_s, check=False)
    finally:
        if log_dir is None:
            shutil.rmtree(logs, ignore_errors=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return PeerRun(output_dir, proc.returncode, proc.stderr[-4000:], wall, cpu,
                   after.ru_maxrss / 1024.0)
