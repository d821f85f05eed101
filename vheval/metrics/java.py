"""The one module that owns Java subprocesses for the COCO caption metrics.

pycocoevalcap's own wrappers write temp files into site-packages, start a JVM per call, have no
timeouts and leave their lock held after an error. vheval runs the *same jars with the same
arguments and the same line protocol*, but:

- the PTB tokenizer runs once for a whole grid, with its temp file under ``vheval.paths.cache_dir()``;
- METEOR is one long-lived process (thread-safe, restarted if it died), every call under a deadline;
- a missing ``java`` raises :class:`~vheval.errors.JavaError` naming the fix.

See docs/design/metrics.md.
"""

from __future__ import annotations

import atexit
import collections
import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from vheval.errors import JavaError
from vheval.paths import cache_dir

__all__ = [
    "JAVA_FIX",
    "PUNCTUATIONS",
    "MeteorProcess",
    "close_meteor_session",
    "java_chatter_hidden",
    "java_executable",
    "java_tmp_dir",
    "meteor_command",
    "meteor_session",
    "ptb_tokenize",
    "pycocoevalcap_dir",
    "tokenizer_command",
]

#: how to get a Java runtime (the Makefile's install step runs the script)
JAVA_FIX = "run scripts/ensure-java.sh (or: apt-get install -y default-jre-headless)"

#: tokens pycocoevalcap's PTBTokenizer drops after tokenizing (copied by reference, see below)
PUNCTUATIONS: tuple[str, ...]

_SENTINEL = "vhevalendofbatchsentinel"


def _load_punctuations() -> tuple[str, ...]:
    from pycocoevalcap.tokenizer import ptbtokenizer

    return tuple(ptbtokenizer.PUNCTUATIONS)


PUNCTUATIONS = _load_punctuations()


def java_executable() -> str:
    """The ``java`` on PATH (``$VHEVAL_JAVA`` overrides); raises JavaError naming the fix."""
    explicit = os.environ.get("VHEVAL_JAVA")
    found = explicit if explicit and Path(explicit).is_file() else shutil.which(explicit or "java")
    if not found:
        raise JavaError(
            "Java runtime not found: the COCO caption metrics (PTB tokenizer, METEOR, SPICE) "
            "run pycocoevalcap's jars",
            hint=JAVA_FIX,
        )
    return found


def pycocoevalcap_dir() -> Path:
    """The installed pycocoevalcap package folder (where its jars are; read-only for us)."""
    from pycocoevalcap.bleu import bleu  # namespace package: locate it through a module file

    return Path(bleu.__file__).resolve().parent.parent


def java_tmp_dir() -> Path:
    """vheval's own folder for Java temp files (never site-packages)."""
    path = cache_dir() / "java-tmp"
    path.mkdir(parents=True, exist_ok=True)
    return path


@contextlib.contextmanager
def java_chatter_hidden(*, verbose: bool = False) -> Iterator[None]:
    """Keep what child JVMs print on the inherited stderr out of the terminal.

    pycocoevalcap's own ``PTBTokenizer`` and ``Meteor`` start Java with stderr inherited, so
    every call prints "PTBTokenizer tokenized N tokens at ..." (vheval's own wrappers capture
    it). Inside this block file descriptor 2 points at a temporary file; if the block fails, the
    last 2,000 bytes are written to the real stderr, so a diagnosis is never lost. With
    ``verbose`` nothing is redirected.
    """
    if verbose:
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(dir=java_tmp_dir(), prefix="stderr-") as sink:
        os.dup2(sink.fileno(), 2)
        failed = True
        try:
            yield
            failed = False
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
            if failed:
                sink.seek(max(0, sink.seek(0, os.SEEK_END) - 2000))
                tail = sink.read().decode("utf-8", "replace")
                if tail.strip():
                    sys.stderr.write(f"java stderr (last lines):\n{tail}\n")


# --------------------------------------------------------------------------- PTB tokenizer


def tokenizer_command(java: str, input_file: Path) -> list[str]:
    """pycocoevalcap's PTBTokenizer command with absolute paths (same class, same flags)."""
    jar = pycocoevalcap_dir() / "tokenizer" / "stanford-corenlp-3.4.1.jar"
    return [java, "-cp", str(jar), "edu.stanford.nlp.process.PTBTokenizer",
            "-preserveLines", "-lowerCase", str(input_file)]


def ptb_tokenize(lines: Sequence[str], *, timeout_s: float = 300.0) -> list[str]:
    """Tokenize many sentences in one JVM, exactly as pycocoevalcap's PTBTokenizer does.

    Args:
        lines: sentences *without* line separators (callers normalise them first).
        timeout_s: wall-clock limit for the tokenizer process.

    Returns:
        One string per input: lower-cased PTB tokens joined by single spaces, with
        pycocoevalcap's punctuation tokens removed.

    Raises:
        JavaError: java missing, the tokenizer failed or timed out, or its output did not line up
            with the input (checked with a trailing sentinel line, so no shift can go unnoticed).
    """
    for i, line in enumerate(lines):
        if "\n" in line or "\r" in line:
            raise ValueError(f"line {i} still contains a line separator; normalise first")
    if not lines:
        return []
    java = java_executable()
    fd, name = tempfile.mkstemp(dir=java_tmp_dir(), prefix="ptb-", suffix=".txt")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(("\n".join([*lines, _SENTINEL]) + "\n").encode("utf-8"))
        try:
            proc = subprocess.run(tokenizer_command(java, Path(name)), cwd=java_tmp_dir(),
                                  capture_output=True, timeout=timeout_s, check=False)
        except subprocess.TimeoutExpired:
            raise JavaError(f"PTB tokenizer timed out after {timeout_s:.0f} s on {len(lines)} "
                            "sentences") from None
        if proc.returncode != 0:
            raise JavaError(f"PTB tokenizer failed (exit {proc.returncode}): "
                            + proc.stderr.decode("utf-8", "replace")[-2000:])
    finally:
        Path(name).unlink(missing_ok=True)
    out = proc.stdout.decode("utf-8").split("\n")
    if len(out) < len(lines) + 1 or out[len(lines)].strip() != _SENTINEL or any(
        x.strip() for x in out[len(lines) + 1:]
    ):
        raise JavaError(f"PTB tokenizer output does not line up with its {len(lines)} input lines "
                        f"(got {len(out)} lines); refusing to score misaligned text")
    punct = set(PUNCTUATIONS)
    # the same post-processing as pycocoevalcap's PTBTokenizer.tokenize
    return [" ".join(w for w in line.rstrip().split(" ") if w not in punct)
            for line in out[: len(lines)]]


# --------------------------------------------------------------------------- METEOR


def meteor_command(java: str) -> list[str]:
    """pycocoevalcap's METEOR command (run with cwd = its meteor folder, like pycocoevalcap)."""
    return [java, "-jar", "-Xmx2G", "meteor-1.5.jar", "-", "-", "-stdio", "-l", "en", "-norm"]


@dataclass(frozen=True, slots=True)
class _Proc:
    popen: subprocess.Popen[bytes]
    stderr_tail: collections.deque[str]


class MeteorProcess:
    """One long-lived METEOR 1.5 JVM speaking pycocoevalcap's stdio protocol.

    Thread-safe (one request at a time), restarted when it has died, and every request runs under
    a deadline after which the JVM is killed and :class:`JavaError` raised. The first request also
    waits for the paraphrase table to load (7-10 s), hence ``startup_timeout_s``.
    """

    def __init__(self, *, timeout_s: float = 120.0, startup_timeout_s: float = 180.0) -> None:
        self.timeout_s = timeout_s
        self.startup_timeout_s = startup_timeout_s
        self._lock = threading.Lock()
        self._proc: _Proc | None = None
        self._fresh = False
        #: how many JVMs this object has started (tests and the bench read it)
        self.starts = 0
        #: SCORE line -> its statistics line, EVAL line -> (total, per-item scores): see
        #: :meth:`_remember` (answers are pure functions of the request)
        self._stats: dict[str, str] = {}
        self._evals: dict[str, tuple[float, tuple[float, ...]]] = {}

    # -- lifecycle
    def _start(self) -> _Proc:
        java = java_executable()
        popen = subprocess.Popen(meteor_command(java), cwd=pycocoevalcap_dir() / "meteor",
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE)
        tail: collections.deque[str] = collections.deque(maxlen=20)

        def drain() -> None:  # stderr must be read or a chatty JVM blocks on a full pipe
            assert popen.stderr is not None
            for raw in popen.stderr:
                tail.append(raw.decode("utf-8", "replace").rstrip())

        threading.Thread(target=drain, daemon=True, name="meteor-stderr").start()
        self.starts += 1
        self._fresh = True
        return _Proc(popen, tail)

    def _ensure(self) -> _Proc:
        if self._proc is None or self._proc.popen.poll() is not None:
            self._proc = self._start()
        return self._proc

    def close(self) -> None:
        """Stop the JVM (idempotent)."""
        with self._lock:
            self._kill()

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        p = proc.popen
        if p.stdin is not None:
            try:
                p.stdin.close()
            except OSError:
                pass
        p.kill()
        p.wait()
        if p.stdout is not None:
            p.stdout.close()

    @property
    def alive(self) -> bool:
        """Whether a JVM is running now."""
        return self._proc is not None and self._proc.popen.poll() is None

    # -- requests
    def score(self, items: Sequence[tuple[str, Sequence[str]]],
              *, timeout_s: float | None = None) -> tuple[float, list[float]]:
        """Corpus METEOR and per-item scores for ``(hypothesis, references)`` pairs.

        The strings sent are built exactly as pycocoevalcap's ``Meteor.compute_score`` builds them
        (one ``SCORE`` line per item, then one ``EVAL`` line), so the numbers are the same.

        Raises:
            JavaError: java missing, the JVM died twice in a row, or the deadline passed.
        """
        if not items:
            raise ValueError("METEOR needs at least one item")
        with self._lock:
            try:
                return self._score_once(items, timeout_s)
            except _Died:
                self._kill()  # restart once: a JVM that died between calls is not the input's fault
                try:
                    return self._score_once(items, timeout_s)
                except _Died as exc:
                    self._kill()
                    raise JavaError(f"METEOR process died: {exc}") from None

    def _score_once(self, items: Sequence[tuple[str, Sequence[str]]],
                    timeout_s: float | None) -> tuple[float, list[float]]:
        lines = [_score_line(hyp, refs) for hyp, refs in items]
        known = [self._stats.get(line) for line in lines]
        if all(k is not None for k in known):
            hit = self._evals.get("EVAL ||| " + " ||| ".join(k or "" for k in known))
            if hit is not None:
                return hit[0], list(hit[1])
        proc = self._ensure()
        limit = timeout_s if timeout_s is not None else self.timeout_s + 0.05 * len(items)
        if self._fresh:
            limit += self.startup_timeout_s
        timed_out = threading.Event()

        def expire() -> None:
            timed_out.set()
            proc.popen.kill()

        timer = threading.Timer(limit, expire)
        timer.daemon = True
        timer.start()
        try:
            stats = [k if k is not None else self._request(proc, line)
                     for line, k in zip(lines, known, strict=True)]
            request = "EVAL ||| " + " ||| ".join(stats)
            answer = self._evals.get(request)
            if answer is None:
                self._send(proc, request)
                scores = [float(self._readline(proc)) for _ in items]
                answer = (float(self._readline(proc)), tuple(scores))
            self._fresh = False
            self._remember(lines, stats, request, answer)
            return answer[0], list(answer[1])
        except _Died:
            if timed_out.is_set():
                self._kill()
                raise JavaError(f"METEOR timed out after {limit:.0f} s on {len(items)} items; "
                                "the process was killed and restarts on the next call") from None
            raise
        except ValueError as exc:  # a non-numeric answer: the protocol is out of step
            self._kill()
            raise JavaError(f"METEOR answered out of protocol: {exc}") from None
        finally:
            timer.cancel()

    def _remember(self, lines: Sequence[str], stats: Sequence[str], request: str,
                  answer: tuple[float, tuple[float, ...]]) -> None:
        """Keep the answers of a completed request. METEOR's ``SCORE`` statistics depend only on
        the line sent, and ``EVAL`` only on the statistics, so a repeated item (an episode in
        its environment's, its split's and the pooled cell; the same SUM caption behind every
        APM of a grid) is answered from here with the very strings the JVM gave."""
        if len(self._stats) > _MEMO_LIMIT:
            self._stats.clear()
        if len(self._evals) > _MEMO_LIMIT // 100:
            self._evals.clear()
        self._stats.update(zip(lines, stats, strict=True))
        self._evals[request] = answer

    def _send(self, proc: _Proc, line: str) -> None:
        stdin = proc.popen.stdin
        assert stdin is not None
        try:
            stdin.write((line + "\n").encode("utf-8"))
            stdin.flush()
        except (BrokenPipeError, OSError) as exc:
            raise _Died(self._why(proc, str(exc))) from None

    def _readline(self, proc: _Proc) -> str:
        stdout = proc.popen.stdout
        assert stdout is not None
        raw = stdout.readline()
        if not raw:
            raise _Died(self._why(proc, "end of output"))
        return raw.decode("utf-8").strip()

    def _request(self, proc: _Proc, line: str) -> str:
        self._send(proc, line)
        return self._readline(proc)

    @staticmethod
    def _why(proc: _Proc, what: str) -> str:
        tail = " | ".join(proc.stderr_tail)
        return f"{what}; java stderr: {tail}" if tail else what


#: most remembered SCORE answers (about 100 bytes each) before the memo starts over
_MEMO_LIMIT = 500_000


class _Died(Exception):
    """Internal: the JVM is gone (EOF or broken pipe)."""


def _score_line(hypothesis: str, references: Sequence[str]) -> str:
    # verbatim the string handling of pycocoevalcap.meteor.meteor.Meteor._stat
    hypothesis = hypothesis.replace("|||", "").replace("  ", " ")
    return " ||| ".join(("SCORE", " ||| ".join(references), hypothesis))


_SESSION: MeteorProcess | None = None
_SESSION_LOCK = threading.Lock()


def meteor_session() -> MeteorProcess:
    """The process-wide METEOR JVM shared by every scoring call (started on first use)."""
    global _SESSION
    with _SESSION_LOCK:
        if _SESSION is None:
            _SESSION = MeteorProcess()
        return _SESSION


def close_meteor_session() -> None:
    """Stop the shared METEOR JVM (also registered with ``atexit``)."""
    with _SESSION_LOCK:
        if _SESSION is not None:
            _SESSION.close()


atexit.register(close_meteor_session)
