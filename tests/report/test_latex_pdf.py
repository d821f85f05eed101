"""The compiled PDF keeps every row and column: no overfull box over 1 pt, and the text of
the PDF holds every row label and every printed number of every table (issue 21 §1).

Runs where pdflatex (scripts/ci-system-deps.sh installs TeX in CI) and pdfminer.six (the
test extra) are present; the PDF's text is extracted with pdfminer (what ``pdftotext`` does).
"""

from __future__ import annotations

import re
import shutil
import subprocess
from collections import Counter
from pathlib import Path

import pytest

from vheval.pipeline.labels import FROM_SCRATCH, UNTRAINED
from vheval.report.build import write_report
from vheval.report.frame import load_frame
from vheval.report.layouts import build_tables
from vheval.report.render import tex_escape


def _ready() -> str | None:
    if shutil.which("pdflatex") is None:
        return "pdflatex not installed (CI installs it with scripts/ci-system-deps.sh)"
    for sty in ("booktabs.sty", "xcolor.sty", "adjustbox.sty", "caption.sty", "microtype.sty"):
        found = subprocess.run(["kpsewhich", sty], capture_output=True, text=True, check=False)
        if not found.stdout.strip():
            return f"{sty} not installed (texlive-latex-extra)"
    try:
        import pdfminer  # noqa: F401
    except ImportError:
        return "pdfminer.six not installed (pip install -e '.[test]')"
    return None


def _compile(folder: Path, name: str) -> str:
    proc = subprocess.run(["pdflatex", "-interaction=nonstopmode", "-halt-on-error", name],
                          cwd=folder, capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout[-3000:]
    return (folder / name).with_suffix(".log").read_text(errors="replace")


def _pdf_text(pdf: Path) -> str:
    from pdfminer.high_level import extract_text

    return str(extract_text(str(pdf)))


def _squash(text: str) -> str:
    return re.sub(r"\s+", "", text)


@pytest.mark.slow
@pytest.mark.skipif(_ready() is not None, reason=str(_ready()))
def test_every_row_and_number_reaches_the_pdf(make_run, tmp_path: Path) -> None:
    """A frame long and wide enough to overflow a page: 9 configurations × 7 environments,
    long names. Table 1 then continues over several floats with one number."""
    envs = tuple(f"env{i}" for i in range(1, 8))
    specs = [("oracle", "gold", "none", f"{FROM_SCRATCH} SUM"),
             ("blip=checkpoints/sum-blip-with-a-long-name", "retrieval", "none", "n/a")]
    for i, arch in enumerate(("bart", "bert", "t5")):
        for obj in ("il", "reinforce"):
            specs.append((f"blip=checkpoints/sum-blip-{i}", f"{arch}=checkpoints/apm-{arch}-{obj}",
                          obj, FROM_SCRATCH))
    specs.append(("blip=checkpoints/sum-blip-0", "bart=checkpoints/apm-bart-untrained", "none",
                  f"{FROM_SCRATCH} SUM, {UNTRAINED} APM"))
    runs = [make_run(f"r{k}", sum=s, apm=a, objective=o, regime=r, envs=envs, seed=k,
                     episodes_per_env=3, seeds=(0,))
            for k, (s, a, o, r) in enumerate(specs)]
    out = tmp_path / "report"
    write_report(runs, out, formats=("latex",))
    log = _compile(out, "tables.tex")
    over = [float(x) for x in re.findall(r"Overfull \\[hv]box \((\d+(?:\.\d+)?)pt too", log)]
    assert all(x <= 1.0 for x in over), over
    raw = _pdf_text(out / "tables.pdf")
    text = _squash(raw)
    # numbers from the unsquashed text: "Environment 1 44.41" must not read as 144.41
    numbers = Counter(n for token in re.split(r"[\s±]+", raw)
                      for n in re.findall(r"\d+\.\d\d", token))
    tables = build_tables(load_frame(runs)).tables
    assert len(tables) >= 7
    for table in tables:
        assert _squash(f"Table {table.number}:") in text, table.id
        wanted: Counter[str] = Counter()
        for block in table.blocks:
            if block.label:
                assert _squash(block.label) in text, (table.id, block.label)
            for row in block.rows:
                assert _squash(row.label) in text, (table.id, row.label)
                for cell in row.cells:
                    if cell.status == "ok":
                        wanted.update([cell.mean_text] + ([cell.std_text] if cell.std_text
                                                          else []))
        for col in table.columns:
            assert _squash(col.label) in text, (table.id, col.label)
        missing = {k: v for k, v in wanted.items() if numbers[k] < v}
        assert not missing, (table.id, missing)
    # the bare tabular compiles inside a user's own float + resizebox (the paper's \input)
    stem = tables[1].id
    (out / "paper.tex").write_text(
        "\\documentclass{article}\\usepackage[T1]{fontenc}\\usepackage{booktabs,xcolor,graphicx}"
        "\\begin{document}\\begin{table}\\caption{Mine}\\resizebox{\\linewidth}{!}{"
        f"\\input{{tables/{stem}_tabular.tex}}}}\\end{{table}}\\end{{document}}\n")
    log = _compile(out, "paper.tex")
    assert "Overfull" not in log
    assert tex_escape("a_b") == r"a\_b"
