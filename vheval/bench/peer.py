"""The peer executor: ``virtualhome-eval`` 0.1.1 (EAI's fork of VirtualHome's evolving graph).

Optional (``pip install vheval[peer]``; ``make install-test`` installs it for CI). It is the
``vh-current`` reference run in this process, so fidelity tests can compare verdicts on programs
nobody tuned to, and ``vheval bench interpreter`` can time a real baseline in the same run.

The harness does what the reference harness of the verdict files does: ``(a.b)`` is rewritten to
``(b)``; every line holding ``[`` that does not start with ``#`` is a candidate step, parsed with
the peer's own ``parse_script_line``; the first line it rejects fails the program there, no step
runs; otherwise steps run one at a time from ``ScriptExecutor``'s own state
(``instance_selection=True``, graph-id mode) and the first step that yields no state, or raises,
is ``first_failed_step``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

from vheval.errors import ConfigError

__all__ = ["PEER_PACKAGE", "PeerVerdict", "load_peer", "peer_available", "to_node_id_form"]

PEER_PACKAGE = "virtualhome-eval==0.1.1"
_DOTTED = re.compile(r"\(\s*\d+\s*\.\s*(\d+)\s*\)")
_LINE_SPLIT = re.compile(r"\r\n|\r|\n")


def to_node_id_form(text: str) -> str:
    """``(script.graph)`` -> ``(graph)``: how EAI writes every id (``json_to_action``)."""
    return _DOTTED.sub(r"(\1)", text)


def peer_available() -> bool:
    """True when the peer package imports."""
    try:
        load_peer()
    except ConfigError:
        return False
    return True


@dataclass(frozen=True, slots=True)
class PeerVerdict:
    """The peer's verdict on one program."""

    executable: bool
    """Every step ran."""
    first_failed_step: int | None
    """0-based candidate index of the first failure (parse or execution)."""
    n_steps: int
    """Candidate step lines."""
    error: str | None
    """The peer's message (``EXCEPTION <type>`` when it crashed)."""


class Peer:
    """The imported peer modules and the two calls the harness needs."""

    def __init__(self) -> None:
        try:
            from virtualhome_eval.simulation.evolving_graph import environment, execution, scripts
        except ImportError as exc:
            raise ConfigError(f"the peer executor is not installed ({exc})",
                              hint=f"pip install --no-deps '{PEER_PACKAGE}' "
                                   "(or the vheval[peer] extra)") from None
        self._env = environment
        self._exe = execution
        self._scripts = scripts

    def load_graph(self, graph: dict[str, Any]) -> Any:
        """The peer's ``EnvironmentGraph`` of a graph dict (an init_and_final file: init)."""
        if "nodes" not in graph and "init_graph" in graph:
            graph = graph["init_graph"]
        return self._env.EnvironmentGraph(graph)

    def run(self, text: str, graph: Any) -> PeerVerdict:
        """Parse and execute ``text`` on a loaded peer graph."""
        sc = self._scripts
        lines: list[Any] = []
        n = 0
        parse_error: tuple[int, str] | None = None
        for raw in _LINE_SPLIT.split(to_node_id_form(text)):
            if "[" not in raw:
                continue
            s = raw.strip()
            if not s or s.startswith("#"):
                continue
            if parse_error is None:
                try:
                    lines.append(sc.parse_script_line(s, n + 1))
                except (sc.ScriptParseException, ValueError) as exc:
                    parse_error = (n, f"{type(exc).__name__}: {exc}")
            n += 1
        if parse_error is not None:
            return PeerVerdict(False, parse_error[0], n, parse_error[1])
        script = sc.Script(lines)
        state = self._env.EnvironmentState(graph, {}, instance_selection=True)
        info = self._exe.ExecutionInfo()
        call = self._exe.ScriptExecutor.call_action_method
        for i in range(len(script)):
            try:
                new = next(call(script.from_index(i), state, info, 0), None)
            except Exception as exc:  # noqa: BLE001 - the peer crashes on some inputs
                return PeerVerdict(False, i, n, f"EXCEPTION {type(exc).__name__}")
            if new is None:
                return PeerVerdict(False, i, n, info.get_error_string())
            state = new
        return PeerVerdict(True, None, n, None)


_PEER: Peer | None = None


def load_peer() -> Peer:
    """The peer (imported once); ConfigError with the install command when absent."""
    global _PEER
    if _PEER is None:
        _PEER = Peer()
    return _PEER
