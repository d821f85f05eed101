"""Grounding script ids to graph nodes, in scene 1 and re-grounded into scenes 2..7."""

from __future__ import annotations

from typing import Any

import pytest

from vheval.env import EnvGraph, candidate_classes, execute, ground_program
from vheval.program import parse_program

WORK = ("[WALK] <home_office> (1.319)\n[FIND] <chair> (1.356)\n[SIT] <chair> (1.356)\n"
        "[FIND] <computer> (1.417)\n[SWITCHON] <computer> (1.417)\n"
        "[TURNTO] <computer> (1.417)\n[LOOKAT] <computer> (1.417)")


def test_graph_ids_are_kept_and_mismatches_warned(scene_graphs: dict[int, Any]) -> None:
    g = EnvGraph.from_dict(scene_graphs[1])
    gr = ground_program(parse_program("[WALK] <kitchen> (1.417)\n[WALK] <computer> (1.417)"), g)
    assert [s.args[0].graph_id for s in gr.program.steps] == [417, 417]
    assert len(gr.warnings) == 1 and "computer" in gr.warnings[0]


def test_equivalent_class_names_ground(scene_graphs: dict[int, Any],
                                       equivalence: dict[str, list[str]]) -> None:
    g = EnvGraph.from_dict(scene_graphs[1])
    gr = ground_program(parse_program("[WALK] <tv> (1)\n[WALK] <kitchen> (1)"), g, id_mode="class",
                        equivalence=equivalence)
    nodes = [g.nodes[s.args[0].graph_id or -1].class_name for s in gr.program.steps]
    assert nodes == ["television", "dining_room"] and gr.ok
    bad = ground_program(parse_program("[WALK] <spaceship> (1)"), g, equivalence=equivalence,
                         id_mode="class")
    assert bad.hallucinated == ("spaceship",) and bad.program.steps[0].args[0].graph_id is None


@pytest.mark.parametrize("scene", range(2, 8))
def test_scene1_program_regrounds_into_other_apartments(
    scene: int, scene_graphs: dict[int, Any], equivalence: dict[str, list[str]]
) -> None:
    g = EnvGraph.from_dict(scene_graphs[scene])
    prog = parse_program(WORK)
    gr = ground_program(prog, g, equivalence=equivalence, keep_graph_ids=False,
                        strategy="executable")
    assert gr.ok
    for before, after in zip(prog.steps, gr.program.steps):
        for r0, r1 in zip(before.args, after.args):
            assert r1.graph_id is not None
            assert g.nodes[r1.graph_id].class_name in candidate_classes(r0.name, equivalence)
    # one node per (name, script id)
    assert len({s.args[0].graph_id for s in gr.program.steps if s.args[0].name == "chair"}) == 1
    assert execute(gr.program, g).executable
