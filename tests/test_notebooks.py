"""The notebooks show omr_freq's figures as pictures.

omr_freq.figures returns matplotlib ``Figure`` objects made outside pyplot. With IPython 9 and
matplotlib-inline 0.2, Jupyter renders such an object as a picture only after ``%matplotlib
inline`` (otherwise it prints ``<Figure size ...>``), so every notebook starts with it. nbmake runs
the notebooks themselves (``make test``); these tests guard the rendering.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks() -> None:
    assert len(NOTEBOOKS) >= 5, f"notebooks found: {[p.name for p in NOTEBOOKS]}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_enables_inline_figures(path: Path) -> None:
    nb = nbformat.read(path, as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "code")
    assert first.source.startswith("%matplotlib inline"), (
        f"{path.name}: the first code cell must start with %matplotlib inline, or Jupyter shows "
        "the figures as text"
    )


def test_a_figure_renders_as_png() -> None:
    """A two-cell notebook in a real kernel: a figures.* Figure comes out as image/png."""
    from nbclient import NotebookClient

    nb = nbformat.v4.new_notebook(
        cells=[
            nbformat.v4.new_code_cell("%matplotlib inline\nfrom omr_freq import compare, figures"),
            nbformat.v4.new_code_cell("figures.step_comparison(compare(5.0))"),
        ],
        metadata={"kernelspec": {"name": "python3", "display_name": "Python 3"}},
    )
    NotebookClient(nb, timeout=120, kernel_name="python3").execute()
    kinds = [set(o.get("data", {})) for o in nb.cells[1].outputs]
    assert any("image/png" in k for k in kinds), f"the figure came out as {kinds}, not a picture"
