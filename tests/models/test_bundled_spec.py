"""``NAME=bundled:CHECKPOINT`` resolves to the checkpoints shipped in the repository."""

from __future__ import annotations

import pytest

from vheval.errors import AdapterError
from vheval.models.checkpoint import resolve_checkpoint
from vheval.paths import BUNDLED_CHECKPOINTS


def test_bundled_names_resolve_to_the_repository_folder() -> None:
    if not (BUNDLED_CHECKPOINTS / "apm-bart-il").is_dir():
        pytest.skip("no bundled checkpoints in this checkout")
    ckpt = resolve_checkpoint("bart", "bundled:apm-bart-il", role="apm")
    assert ckpt.path == (BUNDLED_CHECKPOINTS / "apm-bart-il").resolve()
    assert ckpt.source == "bundled:apm-bart-il"  # the cache key does not depend on the clone path
    assert ckpt.safetensors and ckpt.digest.startswith("sha256:")


@pytest.mark.parametrize("name", ["nope", "", "../fixtures"])
def test_unknown_bundled_names_list_the_known_ones(name: str) -> None:
    with pytest.raises(AdapterError) as info:
        resolve_checkpoint("bart", f"bundled:{name}", role="apm")
    assert "no bundled checkpoint" in str(info.value)
    assert "bundled:" in (info.value.hint or "")
