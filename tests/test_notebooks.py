"""Every notebook runs headless in its quick configuration; each ends in physical checks
(assertions on its own results), so a notebook that runs but computes nonsense fails here."""

from __future__ import annotations

import pytest

from icetank.figures import list_notebooks, run_notebook

BOOKS = list_notebooks()

# What `icetank figures --quick` must write (the paper's figures, the open-water figure and one
# animation), by notebook
EXPECTED = {
    "01_ice_field": ["ice_field_exp4100.png"],  # Figure 6
    "02_towing_calibration": ["figure5_towing_comparison.png"],  # Figure 5
    "03_case_study": ["case_study_figure10.png", "figure9_external_loads.png",
                      "case2_suite1_animation.gif"],  # Figures 10 and 9, the animation
    "04_open_water_tuning": ["openwater_tuning.png"],
}


def test_there_are_notebooks():
    names = {b.stem for b in BOOKS}
    assert {"01_ice_field", "02_towing_calibration", "03_case_study"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("book", BOOKS, ids=lambda b: b.stem)
def test_notebook_quick(book, tmp_path):
    nb = run_notebook(book, quick=True, timeout=900, out_dir=tmp_path)
    outputs = "".join(
        o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    assert "checks passed" in outputs
    assert any(p.suffix == ".png" for p in tmp_path.iterdir()), "the notebook wrote its figure"
    for name in EXPECTED.get(book.stem, []):
        assert (tmp_path / name).is_file(), f"{book.name} did not write {name}"
