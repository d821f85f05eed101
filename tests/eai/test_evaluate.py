"""Each EAI defect and definition the compat policy reproduces, on a minimal plan, with what the
corrected policy does instead (docs/design/eai.md lists them)."""

from __future__ import annotations

from pathlib import Path

import pytest

from vheval.eai.errors import ADDITIONAL
from vheval.eai.evaluate import POLICIES, PlanVerdict, PreparedTask, evaluate_plan, prepare_task
from vheval.eai.summary import summarise
from vheval.eai.synth import gold_steps, plan_text
from vheval.eai.tasks import iter_tasks, load_task_set

COMPAT, CORRECTED = POLICIES["compat"], POLICIES["corrected"]
FRIDGE = ('{"WALK": ["dining_room", 201], "WALK": ["food_food", 1000], '
          '"FIND": ["food_food", 1000], "GRAB": ["food_food", 1000], "FIND": ["freezer", 289], '
          '"OPEN": ["freezer", 289], "PUTIN": ["food_food", 1000, "freezer", 289]}')


@pytest.fixture(scope="module")
def tasks(shared_vh: Path) -> dict[str, PreparedTask]:
    ts = load_task_set(shared_vh)
    return {t.spec.file_id: prepare_task(t) for t in iter_tasks(ts, {"152_2", "1027_2", "27_2"})}


def both(p: PreparedTask, text: str) -> tuple[PlanVerdict, PlanVerdict]:
    return evaluate_plan(p, text, COMPAT), evaluate_plan(p, text, CORRECTED)


def test_gold_plan_is_executable_but_never_scored_in_compat(tasks: dict[str, PreparedTask]
                                                           ) -> None:
    a, b = both(tasks["152_2"], FRIDGE)
    assert a.executable and not a.scored and not a.success and not a.in_error_info
    assert b.executable and b.scored and b.success


def test_tasks_with_two_relation_goals_leave_eais_task_set(tasks: dict[str, PreparedTask]
                                                          ) -> None:
    p = tasks["27_2"]
    text = plan_text(gold_steps(p.gold_actions))
    a, b = both(p, text)
    assert not a.counted and b.counted and b.success and b.edge_match == 2
    assert summarise("m", [a]).crash is not None  # no plan left: eai-eval divides by zero


def test_zero_argument_steps_vanish_in_compat(tasks: dict[str, PreparedTask]) -> None:
    text = ('{"WALK": ["bedroom", 67], "WALK": ["bed", 105], "LIE": ["bed", 105], '
            '"SLEEP": []}')
    a, b = both(tasks["1027_2"], text)
    assert a.executed == ("[WALK] <bedroom> (67)", "[WALK] <bed> (105)", "[LIE] <bed> (105)")
    assert a.action_match == 0 and not a.success
    assert b.executed[-1] == "[SLEEP]" and b.success


def test_a_list_that_is_not_json_counts_twice(tasks: dict[str, PreparedTask]) -> None:
    a, b = both(tasks["152_2"], '{"WALK": ["dining_room" 201]}')
    assert a.error_type == b.error_type == "parsing error"
    assert (a.parse_count, b.parse_count) == (2, 1)
    assert summarise("m", [a]).counts["parsing"] == 2  # 200% of one plan
    assert summarise("m", [a]).crash is not None  # no action goal in the set: a zero division
    rates = summarise("m", [b], zero_rates=True).summary
    assert rates is not None and rates["goal_evaluation"]["action_goal"] is None


def test_plugin_is_a_hallucination_in_compat(tasks: dict[str, PreparedTask]) -> None:
    text = '{"WALK": ["freezer", 289], "PLUGIN": ["freezer", 289]}'
    a, b = both(tasks["152_2"], text)
    assert a.error_type == "hallucination error"
    assert b.error_type != "hallucination error"


def test_already_satisfied_step_is_an_additional_step_and_the_plan_goes_on(
        tasks: dict[str, PreparedTask]) -> None:
    text = FRIDGE.replace('"OPEN": ["freezer", 289]',
                          '"OPEN": ["freezer", 289], "OPEN": ["freezer", 289]')
    for v in both(tasks["152_2"], text):
        assert v.executable and v.runtime == (ADDITIONAL,) and v.success


def test_missing_precondition_that_held_before_is_a_wrong_order(
        tasks: dict[str, PreparedTask]) -> None:
    text = ('{"WALK": ["freezer", 289], "WALK": ["bathroom", 1], "OPEN": ["freezer", 289]}')
    a, b = both(tasks["152_2"], text)
    assert a.error_type == b.error_type == "wrong_temporal_order"
    assert a.error_action == "[OPEN] <freezer> (289)"
    a2, _ = both(tasks["152_2"], '{"WALK": ["bathroom", 1], "OPEN": ["freezer", 289]}')
    assert a2.error_type == "missing_step"


def test_ids_as_strings_and_objects_outside_the_relevant_list(
        tasks: dict[str, PreparedTask]) -> None:
    a, b = both(tasks["152_2"], FRIDGE.replace("201]", '"201"]'))
    assert a.executable and b.success
    # a scene object EAI did not list: a hallucination there, a plain step here
    p = tasks["152_2"]
    nid, name = next((i, n) for i, n in sorted(p.classes.items())
                     if f"{n}_{i}" not in p.relevant and n in ("kitchen", "bathroom", "bedroom",
                                                               "livingroom", "sofa", "tv"))
    a, b = both(p, f'{{"WALK": ["{name}", {nid}]}}')
    assert a.error_type == "hallucination error" and b.executable


def test_untagged_failures_abort_eai_and_are_missing_steps_here(
        tasks: dict[str, PreparedTask]) -> None:
    a, b = both(tasks["152_2"], '{"WALK": ["food_food", 1000], "PUTOBJBACK": ["food_food", 1000]}')
    assert a.crash is not None and "Unknown error code None" in a.crash
    assert b.error_type == "missing_step"
    a, b = both(tasks["152_2"], '{"walk": ["freezer", 289]}')
    assert a.crash is not None and b.executable
