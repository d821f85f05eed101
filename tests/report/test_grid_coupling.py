"""``coupling`` as a grid axis (issue 14): grids without it expand exactly as before."""

from __future__ import annotations

from pathlib import Path

from vheval.report.grid import expand_grid, load_grid

ROOT = Path(__file__).resolve().parents[2]


def test_latent_grid_expands_with_per_cell_coupling(tmp_path: Path) -> None:
    spec = load_grid(ROOT / "reports" / "latent_grid.toml")
    cells = {(c.sum, c.coupling) for c in expand_grid(spec, tmp_path)}
    assert cells == {("blip=bundled:sum-blip", "text"), ("oracle", "text"),
                     ("blip=bundled:sum-blip-latent-il", "latent")}


def test_grids_without_coupling_keep_their_run_hashes(tmp_path: Path) -> None:
    spec = load_grid(ROOT / "reports" / "demo_grid.toml")
    for cfg in expand_grid(spec, tmp_path):
        assert cfg.coupling == "text" and "coupling" not in cfg.identity()
