"""Verdict-for-verdict agreement with VirtualHome's executor (reference verdict files).

Thresholds are the issue's; the numbers themselves are in docs/design/interpreter.md and
``scripts/verdict_diff.py`` lists every disagreement.
"""

from __future__ import annotations

import pytest

from vheval.bench.interpreter import FidelityReport

pytestmark = pytest.mark.slow

PROFILES = ("vh-dataset", "vh-current")


@pytest.mark.parametrize("semantics", PROFILES)
def test_every_record_is_judged(fidelity: FidelityReport, semantics: str) -> None:
    assert len(fidelity.select(semantics)) == 1036
    assert len(fidelity.select(semantics, originals=True)) == 518


@pytest.mark.parametrize("semantics", PROFILES)
def test_executable_agrees_on_every_original(fidelity: FidelityReport, semantics: str) -> None:
    bad = [o for o in fidelity.select(semantics, originals=True)
           if o.executable != o.ref_executable]
    assert bad == []


@pytest.mark.parametrize("semantics", PROFILES)
def test_executable_agrees_on_995_permille_of_all_records(fidelity: FidelityReport,
                                                         semantics: str) -> None:
    recs = fidelity.select(semantics)
    agree = sum(o.executable == o.ref_executable for o in recs)
    assert agree / len(recs) >= 0.995


@pytest.mark.parametrize("semantics", PROFILES)
def test_first_failed_step_agrees_on_98_percent_of_failures(fidelity: FidelityReport,
                                                           semantics: str) -> None:
    recs = [o for o in fidelity.select(semantics) if not o.ref_executable]
    assert recs
    agree = sum(o.first_failed_step == o.ref_first_failed_step for o in recs)
    assert agree / len(recs) >= 0.98


@pytest.mark.parametrize("semantics", PROFILES)
def test_step_counts_agree(fidelity: FidelityReport, semantics: str) -> None:
    assert [o for o in fidelity.select(semantics) if o.n_steps != o.ref_n_steps] == []


def test_vh_dataset_final_state_equals_dataset_final_graph(fidelity: FidelityReport) -> None:
    orig = fidelity.select("vh-dataset", originals=True)
    assert all(o.final_matches is True for o in orig), [
        o.program_file for o in orig if o.final_matches is not True]


def test_vh_current_final_state_matches_reference_comparison(fidelity: FidelityReport) -> None:
    # The reference says 315 of its final states equal the dataset's; ours must agree record
    # by record (the differences are the H2 WALK-closeness rule).
    orig = [o for o in fidelity.select("vh-current", originals=True) if o.executable]
    assert [o.program_file for o in orig if o.final_matches != o.ref_final_matches] == []
    assert sum(bool(o.final_matches) for o in orig) == 315


@pytest.mark.parametrize("semantics", PROFILES)
def test_error_messages_match_except_reference_crashes(fidelity: FidelityReport,
                                                       semantics: str) -> None:
    recs = [o for o in fidelity.select(semantics) if not o.ref_executable
            and not (o.ref_error or "").startswith("EXCEPTION")]
    assert [(o.program_file, o.mutation) for o in recs if o.error != o.ref_error] == []


def test_every_gold_program_with_a_goal_spec_succeeds(fidelity: FidelityReport) -> None:
    assert fidelity.goals_checked == 338  # 342 less EAI's 4 goals with no condition (no goal)
    assert fidelity.goal_failures == []
