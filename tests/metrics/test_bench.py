"""The metrics benchmark's data building and comparison (the timed run itself is `vheval bench`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from vheval.bench import metrics as B
from vheval.errors import DataError


@pytest.fixture(scope="module")
def texts(shared_vh: Path) -> list[tuple[str, str]]:
    return B.load_program_texts(shared_vh)


def test_loads_the_official_program_files(texts: list[tuple[str, str]]) -> None:
    assert len(texts) == 518
    name, text = texts[0]
    assert "executable_programs/" in name and name.endswith(".txt")
    assert "[" in text


def test_pairs_are_deterministic_and_perturbed(texts: list[tuple[str, str]]) -> None:
    a, b = B.bench_pairs(texts, 40), B.bench_pairs(texts, 40)
    assert a == b and len(a) == 40 and len({k for k, _, _ in a}) == 40
    assert all(len(refs) == 2 and refs[0] and hyp for _, refs, hyp in a)
    changed = sum(hyp != refs[0] for _, refs, hyp in a)
    assert changed >= 30  # most hyps differ from the gold words


def test_cells_round_robin(texts: list[tuple[str, str]]) -> None:
    cells = B.bench_cells(B.bench_pairs(texts, 130), 63)
    assert len(cells) == 63 and list(cells)[:2] == ["cell00", "cell01"]
    assert sorted({len(r) for r, _ in cells.values()}) == [2, 3]
    assert all(r.keys() == h.keys() for r, h in cells.values())


def test_max_diff_sees_any_difference() -> None:
    a = {"c": {"CIDEr": (1.0, [1.0, 2.0])}}
    assert B._max_diff(a, {"c": {"CIDEr": (1.0, [1.0, 2.0])}}) == 0.0
    assert B._max_diff(a, {"c": {"CIDEr": (1.0, [1.0, 2.5])}}) == 0.5
    assert B._max_diff(a, {"c": {"CIDEr": (1.0, [1.0])}}) == float("inf")


def test_no_programs_is_a_data_error(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no VirtualHome program files"):
        B.load_program_texts(tmp_path)
    with pytest.raises(DataError, match="exceeds"):
        B.run_metrics_bench(tmp_path, n_pairs=2, n_cells=5)
