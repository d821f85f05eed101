"""Builds a Hugging Face hub cache (the layout ``huggingface_hub`` writes) at test time.

``HF_HOME/hub/models--ORG--NAME/`` with ``refs/main`` (the revision), ``blobs/`` (files named by
content hash: sha256 for weights as for LFS files, git blob sha1 otherwise) and
``snapshots/REV/`` holding relative symlinks into ``blobs/``. Each repo gets tiny random weights
but its real file names, processor, tokenizer and generation configs
(:func:`vheval.models.spec_build.save_spec_checkpoint`).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

from vheval.models.hub_configs import RepoSpec
from vheval.models.spec_build import save_spec_checkpoint


def _blob_name(name: str, data: bytes) -> str:
    if name.endswith(".safetensors"):
        return hashlib.sha256(data).hexdigest()
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def write_repo(hub: Path, repo: str, files: Path) -> Path:
    """Lay ``files`` (a folder) out as one cached repo; returns its snapshot folder."""
    org, name = repo.split("/")
    root = hub / f"models--{org}--{name}"
    contents = {p.name: p.read_bytes() for p in sorted(files.iterdir()) if p.is_file()}
    rev = hashlib.sha1(b"".join(n.encode() + hashlib.sha256(d).digest()
                                for n, d in contents.items())).hexdigest()
    (root / "blobs").mkdir(parents=True, exist_ok=True)
    (root / "refs").mkdir(exist_ok=True)
    (root / "refs" / "main").write_text(rev)
    snapshot = root / "snapshots" / rev
    snapshot.mkdir(parents=True, exist_ok=True)
    for fname, data in contents.items():
        blob = root / "blobs" / _blob_name(fname, data)
        blob.write_bytes(data)
        (snapshot / fname).symlink_to(os.path.relpath(blob, snapshot))
    return snapshot


def write_hub_cache(hf_home: Path, repos: Sequence[RepoSpec], texts: Iterable[str]) -> Path:
    """The cache under ``hf_home`` (set ``HF_HOME`` to it); returns ``hf_home / "hub"``."""
    hub = hf_home / "hub"
    corpus = list(texts)
    with tempfile.TemporaryDirectory(prefix="vheval-hub-") as tmp:
        for i, spec in enumerate(repos):
            staging = save_spec_checkpoint(spec, Path(tmp) / str(i), texts=corpus)
            write_repo(hub, spec.repo, staging)
    return hub
