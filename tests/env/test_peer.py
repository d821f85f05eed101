"""Verdict for verdict with the peer executor (virtualhome-eval 0.1.1, EAI's fork = vh-current)
on input nobody tuned to: the 1036 verdict records in EAI's ``(node_id)`` form, and seeded
generated programs (retargeted to the 14 example scenes, splices, random verbs and objects,
long 100-300 step programs, language-model text noise, grab/drop/room walks).

CI installs the peer (``make install-test``) and sets CI=true: there a missing peer fails these
tests instead of skipping them.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from tests.env.peer_programs import KINDS, generate, load_graphs
from vheval.bench.interpreter import FidelityReport
from vheval.bench.peer import Peer
from vheval.env import EnvGraph, execute

pytestmark = pytest.mark.peer

N_PER_KIND = 150  # 900 programs: about 10-20 s on a shared 2-core machine
N_GRAB_DROP = 2000  # the set-order kind alone: before the sets were replayed, 37 of these
# 2000 disagreed (1.9%); about 40-80 s on a shared 2-core machine


@pytest.fixture(scope="module")
def the_peer(peer: Peer | None) -> Peer:
    if peer is None:
        if os.environ.get("CI"):
            pytest.fail("the peer executor is not installed in CI (make install-test installs "
                        "virtualhome-eval==0.1.1)")
        pytest.skip("peer executor not installed (pip install --no-deps virtualhome-eval==0.1.1)")
    return peer


@pytest.fixture(scope="module")
def scenes(shared_vh: Path) -> dict[str, dict[str, Any]]:
    return load_graphs(shared_vh / "example_graphs")


@pytest.mark.slow
def test_node_id_form_of_every_record_agrees_with_peer(the_peer: Peer,
                                                       fidelity: FidelityReport) -> None:
    outs = fidelity.peer_outcomes
    assert len(outs) == 1036
    bad = [o for o in outs if o[2] != o[3]]
    assert bad == []
    assert sum(1 for o in outs if o[1] is None) == 518


def _compare(the_peer: Peer, scenes: dict[str, dict[str, Any]], texts: list[str],
             equivalence: dict[str, list[str]], seed: int, *, n_per_kind: int = N_PER_KIND,
             kinds: tuple[str, ...] = KINDS
             ) -> tuple[Counter[tuple[str, bool]], list[tuple[str, str, str, Any, Any]]]:
    graphs = {k: EnvGraph.from_dict(v) for k, v in scenes.items()}
    peer_graphs = {k: the_peer.load_graph(v) for k, v in scenes.items()}
    stats: Counter[tuple[str, bool]] = Counter()
    bad = []
    for kind, name, text in generate(texts, graphs, equivalence, n_per_kind=n_per_kind,
                                     seed=seed, kinds=kinds):
        pv = the_peer.run(text, peer_graphs[name])
        ours = execute(text, graphs[name], semantics="vh-current", id_mode="node")
        theirs = (pv.executable, pv.first_failed_step, pv.n_steps)
        mine = (ours.executable, ours.first_failed_step, ours.n_steps)
        stats[kind, ours.executable] += 1
        if theirs != mine:
            bad.append((kind, name, text, theirs, mine))
    return stats, bad


def test_generated_programs_agree_with_peer(the_peer: Peer, scenes: dict[str, dict[str, Any]],
                                            shared_vh: Path, equivalence: dict[str, list[str]]
                                            ) -> None:
    recs = (shared_vh / "reference_verdicts_vh_current.jsonl").read_text().splitlines()
    texts = [json.loads(x)["program_text"] for x in recs if x.strip()]
    stats, bad = _compare(the_peer, scenes, texts, equivalence, seed=11)
    for kind in KINDS:  # every kind ran, with both verdicts represented overall
        assert stats[kind, True] + stats[kind, False] == N_PER_KIND
    assert sum(v for (k, ok), v in stats.items() if ok) > 100
    assert sum(v for (k, ok), v in stats.items() if not ok) > 100
    assert [b[:2] + b[3:] for b in bad] == []  # every kind agrees exactly


@pytest.mark.slow
def test_grab_drop_programs_agree_with_peer_exactly(the_peer: Peer,
                                                   scenes: dict[str, dict[str, Any]],
                                                   equivalence: dict[str, list[str]]) -> None:
    """Objects carried between rooms, dropped (then inside two rooms), walked to and watched:
    the verdict turns on which room the reference's INSIDE set yields first, and on GRAB's
    origin. The stored sets are replayed (vheval.env.refsets), so every verdict agrees."""
    stats, bad = _compare(the_peer, scenes, [], equivalence, seed=11,
                          n_per_kind=N_GRAB_DROP, kinds=("grab_drop",))
    assert stats["grab_drop", True] + stats["grab_drop", False] == N_GRAB_DROP
    assert stats["grab_drop", True] > 100 and stats["grab_drop", False] > 100
    assert [b[1:] for b in bad] == []


_SET_ORDER_CASE = ("[WALK] <phone> (47)\n[GRAB] <phone> (47)\n[WALK] <floor> (272)\n"
                   "[DROP] <phone> (47)\n[WALK] <phone> (47)\n[TURNTO] <drawing> ({d})\n"
                   "[WATCH] <drawing> ({d})")


@pytest.mark.parametrize("drawing", [118, 296])
def test_room_of_an_object_inside_two_rooms_follows_cpython_set_order(
        the_peer: Peer, scenes: dict[str, dict[str, Any]], drawing: int) -> None:
    raw = scenes["TrimmedTestScene3_graph"]
    text = _SET_ORDER_CASE.format(d=drawing)
    pv = the_peer.run(text, the_peer.load_graph(raw))
    ours = execute(text, EnvGraph.from_dict(raw), semantics="vh-current")
    assert (ours.executable, ours.first_failed_step) == (pv.executable, pv.first_failed_step)
    # the two drawings are in different rooms: one of the two programs fails at WATCH
    assert pv.executable is (drawing == 296)
