"""Run ``transformers serve`` on 127.0.0.1 for a local model folder, for as long as a ``with``
block lasts (tests and ``vheval bench llm``; offline: no hub, no update check).

The server is a child process in its own process group; leaving the block terminates that group
(then kills it after 10 s), so no server outlives its user.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from types import TracebackType
from typing import IO, Self

from vheval.errors import AdapterError

__all__ = ["LocalServer", "free_port"]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LocalServer:
    """``transformers serve MODEL_DIR --host 127.0.0.1 --port P --device cpu``.

    Args:
        model_dir: a local model folder with a chat template (the served model's name is this
            path as given).
        log: where the server's output goes (a file; default: discarded).
        startup_timeout_s: how long :meth:`__enter__` waits for ``/v1/models`` to answer.
        extra_args: more ``transformers serve`` flags (``--continuous-batching``...).
    """

    def __init__(self, model_dir: str | Path, *, log: Path | None = None,
                 startup_timeout_s: float = 600.0, extra_args: tuple[str, ...] = ()) -> None:
        self.model = str(model_dir)
        self.port = free_port()
        self.base_url = f"http://127.0.0.1:{self.port}/v1"
        self.log = log
        self.startup_timeout_s = startup_timeout_s
        self.extra_args = extra_args
        self.proc: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> Self:
        env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_HUB_DISABLE_UPDATE_CHECK": "1",
               "TRANSFORMERS_NO_ADVISORY_WARNINGS": "1", "OMP_NUM_THREADS": "1"}
        out: IO[bytes] | int = (open(self.log, "wb") if self.log is not None
                                else subprocess.DEVNULL)
        cmd = [sys.executable, "-m", "transformers.cli.transformers", "serve", self.model,
               "--host", "127.0.0.1", "--port", str(self.port), "--device", "cpu",
               "--log-level", "warning", *self.extra_args]
        self.proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env,
                                     start_new_session=True)
        if not isinstance(out, int):
            out.close()
        deadline = time.monotonic() + self.startup_timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self.stop()
                raise AdapterError(f"transformers serve exited with code {self.proc.returncode} "
                                   f"before answering (log: {self.log or 'discarded'})",
                                   hint="pip install 'transformers[serving]'")
            try:
                with urllib.request.urlopen(f"{self.base_url}/models", timeout=2) as resp:
                    if resp.status == 200:
                        return self
            except (urllib.error.URLError, OSError):
                time.sleep(0.25)
        self.stop()
        raise AdapterError(f"transformers serve did not answer on {self.base_url} within "
                           f"{self.startup_timeout_s:.0f} s (log: {self.log or 'discarded'})")

    def stop(self) -> None:
        """Terminate the server's process group (kill it after 10 s)."""
        proc = self.proc
        if proc is None or proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        except ProcessLookupError:
            pass

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()
