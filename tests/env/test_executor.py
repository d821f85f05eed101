"""Executor behaviour on TrimmedTestScene1 (ids from the scene file)."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from vheval.env import EnvGraph, Goal, Simulator, execute
from vheval.program import parse_program

# TrimmedTestScene1: character 65 starts in bathroom 1; bedroom 67, dining_room 201,
# home_office 319; computer 417 (home office), chair 103 (bedroom), door 44 (bathroom|bedroom).


@pytest.fixture(scope="module")
def scene1(scene_graphs: dict[int, dict[str, Any]]) -> EnvGraph:
    return EnvGraph.from_dict(scene_graphs[1])


def test_walk_then_switch_on_changes_state(scene1: EnvGraph) -> None:
    res = execute("[WALK] <computer> (1.417)\n[SWITCHON] <computer> (1.417)", scene1)
    assert res.executable and res.first_failed_step is None and res.exec_rate == 1.0
    final = res.final_env()
    assert "ON" in final.states(417) and "OFF" not in final.states(417)
    assert final.has_edge(65, "INSIDE", 319) and final.has_edge(65, "CLOSE", 417)


def test_execute_never_modifies_its_graph(scene1: EnvGraph) -> None:
    before = (scene1.state_set(), scene1.edge_set())
    execute("[WALK] <computer> (1.417)\n[SWITCHON] <computer> (1.417)\n[GRAB] <x> (1.9)",
            scene1)
    assert (scene1.state_set(), scene1.edge_set()) == before


def test_dataset_binding_requires_walk_under_the_same_name(scene1: EnvGraph) -> None:
    prog = "[SWITCHON] <computer> (1.417)"
    ds = execute(prog, scene1)
    assert ds.error_category == "precondition:not_found"
    assert ds.error == ('<computer> (417) cannot be found when executing '
                        '"[SWITCHON] <computer> (417) [1]"')
    cur = execute(prog, scene1, semantics="vh-current")
    assert cur.error_category == "precondition:not_close"
    renamed = execute("[WALK] <cup> (1.417)\n[SWITCHON] <computer> (1.417)", scene1)
    assert renamed.first_failed_step == 1
    assert renamed.error_category == "precondition:not_found"
    assert any("417" in w for w in renamed.warnings)


def test_unknown_graph_id_is_a_hallucinated_object(scene1: EnvGraph) -> None:
    res = execute("[WALK] <bathroom> (1.1)\n[WALK] <food_turkey> (1.2439)", scene1)
    assert (res.executable, res.first_failed_step, res.error_category) == (
        False, 1, "hallucinated_object")
    assert res.n_executed == 1 and res.exec_rate == 0.5


def test_script_ids_are_grounded_by_class_consistently(scene1: EnvGraph) -> None:
    res = execute("[WALK] <chair> (1)\n[WALK] <chair> (2)\n[FIND] <chair> (1)", scene1,
                  id_mode="class")
    assert res.executable
    assert [s.node_ids for s in res.steps] == [(103,), (106,), (103,)]
    missing = execute("[WALK] <spaceship> (1)", scene1, id_mode="class")
    assert missing.error_category == "hallucinated_object"


def test_parse_failure_is_reported_at_the_rejected_line(scene1: EnvGraph) -> None:
    res = execute("[WALK] <bathroom> (1.1)\n[WALK] <bedroom>\n[RUN] <toilet> (1.37)", scene1)
    assert res.executable is False
    assert res.first_failed_step == 1 and res.error_category == "wrong_arity"
    assert res.error == ('ScriptParseException: Wrong number of parameters for "WALK". '
                         "Got 0, expected 1")
    assert res.n_steps == 3 and res.n_executed == 0 and res.exec_rate == 0.0
    unknown = execute("[FLY] <bedroom> (1.67)", scene1)
    assert unknown.error_category == "unknown_action"


def test_empty_program_is_executable_with_zero_rate(scene1: EnvGraph) -> None:
    res = execute("just a title\nand a description\n", scene1)
    assert res.executable and res.n_steps == 0 and res.exec_rate == 0.0


def test_lookat_short_has_no_executor(scene1: EnvGraph) -> None:
    res = execute("[LOOKAT_SHORT] <bathroom> (1.1)", scene1)
    assert res.error_category == "unknown_action"


def test_closed_door_blocks_walk_only_in_vh_dataset(scene_graphs: dict[int, Any]) -> None:
    data = copy.deepcopy(scene_graphs[1])
    for node in data["nodes"]:
        if node["id"] == 44:
            node["states"] = ["CLOSED"]
    g = EnvGraph.from_dict(data)
    ds = execute("[WALK] <bedroom> (1.67)", g)
    assert ds.error_category == "precondition:door_closed"
    assert ds.error is not None and ds.error.startswith("Door(s) <door> (44) between")
    assert execute("[WALK] <door> (1.44)", g).executable  # the nearest closed door itself
    assert execute("[WALK] <bedroom> (1.67)", g, semantics="vh-current").executable


def test_regrab_differs_between_profiles(scene1: EnvGraph) -> None:
    prog = "[WALK] <chair> (1.103)\n[GRAB] <chair> (1.103)\n[GRAB] <chair> (1.103)"
    ds = execute(prog, scene1)
    assert ds.executable
    final = ds.final_env()
    assert final.has_edge(65, "HOLDS_RH", 103) and final.has_edge(65, "HOLDS_LH", 103)
    cur = execute(prog, scene1, semantics="vh-current")
    assert (cur.first_failed_step, cur.error_category) == (2, "precondition:already_grabbed")


def test_sit_then_walk_fails_while_seated(scene1: EnvGraph) -> None:
    res = execute("[WALK] <chair> (1.103)\n[SIT] <chair> (1.103)\n[WALK] <bathroom> (1.1)",
                  scene1)
    assert (res.first_failed_step, res.error_category) == (2, "precondition:seated")


def test_affordance_and_hands(scene1: EnvGraph) -> None:
    res = execute("[WALK] <computer> (1.417)\n[GRAB] <computer> (1.417)", scene1)
    assert res.error_category == "affordance"
    assert "is not grabbable" in (res.error or "")


def test_per_step_history_replays_to_each_state(scene1: EnvGraph) -> None:
    res = execute("[WALK] <bedroom> (1.67)\n[WALK] <computer> (1.417)", scene1)
    assert res.state_at(0).has_edge(65, "INSIDE", 1)
    assert res.state_at(1).has_edge(65, "INSIDE", 67)
    assert res.state_at(2).has_edge(65, "INSIDE", 319)
    assert all(s.changes for s in res.steps)


def test_simulator_steps_undo_and_goal(scene1: EnvGraph) -> None:
    sim = Simulator(scene1, id_mode="class")
    assert sim.step("[WALK] <computer> (1.417)").ok
    assert sim.character_room() == "home_office"
    failed = sim.step("[GRAB] <computer> (1.417)")
    assert not failed.ok and failed.error_category == "affordance"
    goal = Goal(node_states=((417, "ON"),), edges=((65, "INSIDE", 319),))
    assert sim.goal_status(goal) == (False, 0.5)
    assert sim.step("[SWITCHON] <computer> (1.417)").ok
    assert sim.goal_status(goal) == (True, 1.0)
    assert sim.undo()
    assert sim.goal_status(goal) == (False, 0.5)
    assert scene1.states(417) == frozenset({"OFF"})


def test_goals_from_eai_and_from_graphs(scene1: EnvGraph) -> None:
    prog = "[WALK] <computer> (1.417)\n[SWITCHON] <computer> (1.417)"
    res = execute(prog, scene1)
    goal = Goal.from_graphs(scene1, res.final_env())
    assert (417, "ON") in goal.node_states
    assert execute(prog, scene1, goal=goal).success is True
    partial = execute("[WALK] <computer> (1.417)", scene1, goal=goal)
    assert partial.success is False and partial.gcr is not None and 0 < partial.gcr < 1
    eai = Goal.from_eai({"actions": ["SWITCHON", "LOOKAT|WATCH"],
                         "goal": [{"id": 417, "class_name": "computer", "state": "ON"}]})
    r = execute(prog, scene1, goal=eai)
    assert (r.success, r.gcr) == (False, pytest.approx(2 / 3))


def test_gold_relative_categories(scene1: EnvGraph) -> None:
    gold = "[WALK] <computer> (1.417)\n[SWITCHON] <computer> (1.417)"
    missing = execute("[SWITCHON] <computer> (1.417)", scene1, gold=gold)
    assert missing.gold_category == "missing_step"
    order = execute("[SWITCHON] <computer> (1.417)\n[WALK] <computer> (1.417)", scene1,
                    gold=gold)
    assert order.gold_category == "wrong_order"
    extra = execute("[WALK] <computer> (1.417)\n[GRAB] <computer> (1.417)", scene1, gold=gold)
    assert extra.gold_category == "additional_step"


def test_program_objects_and_text_give_the_same_verdict(scene1: EnvGraph) -> None:
    text = "[WALK] <bathroom> (1.1)\n[ WALK ] <bedroom> (1.67)\n[RUN] <toilet> (1.37)"
    a, b = execute(text, scene1), execute(parse_program(text), scene1)
    assert (a.executable, a.first_failed_step, a.error_category) == (
        b.executable, b.first_failed_step, b.error_category) == (False, 1, "parse_error")


def test_simulator_grounds_script_ids_across_steps(scene1: EnvGraph) -> None:
    sim = Simulator(scene1, id_mode="class")
    first = sim.step("[WALK] <chair> (1)")
    second = sim.step("[WALK] <chair> (2)")
    again = sim.step("[FIND] <chair> (1)")
    assert first.ok and second.ok and again.ok
    assert first.node_ids == again.node_ids == (103,) and second.node_ids == (106,)
