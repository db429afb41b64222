"""The PDF report builds in a temporary folder, carries the ledger's verdicts, and is atomic."""

from __future__ import annotations

import re

import pytest
from pypdf import PdfReader

from omr_freq import report
from omr_freq.claims import evaluate_claims
from omr_freq.errors import ReportError
from omr_freq.frequency import compare
from omr_freq.params import RobotParams


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "omr_freq_report.pdf"
    msgs: list[str] = []
    report.build_report(out, progress=msgs.append)
    return out, msgs


def _text(path) -> str:
    return "\n".join(page.extract_text() or "" for page in PdfReader(path).pages)


def test_report_contains_ledger_verdicts(built):
    path, msgs = built
    text = re.sub(r"\s+", " ", _text(path))
    assert msgs, "no progress messages"
    for c in evaluate_claims(5.0):
        # Long ids may be hyphenated across table lines; the explanation list repeats each id.
        assert f"{c.id} ({c.verdict})" in text, f"report lacks '{c.id} ({c.verdict})'"
    assert "Claims ledger" in text and "Derivations" in text
    assert "Time domain" in text and "Theorems 1 and 2" in text
    for name in (
        "peaking-posture",
        "peaking-velocity",
        "sinusoid",
        "stochastic",
        "circle",
        "square",
    ):
        assert name in text, f"scenario {name} missing from the report"
    assert "control" in text and "commit" in text


def test_report_has_vector_figures(built):
    path, _ = built
    reader = PdfReader(path)
    assert len(reader.pages) >= 4
    # SVG figures are embedded as vector XObjects, not raster images.
    rasters = sum(len(p.images) for p in reader.pages)
    assert rasters == 0, f"{rasters} raster images in the report; figures should be vector"


def test_failed_build_leaves_no_file(tmp_path, monkeypatch):
    out = tmp_path / "r.pdf"
    monkeypatch.setattr(report, "typst_source", lambda *a, **k: "#let x = (\n")  # broken typst
    # The runs are not needed to reach typst: stand-ins keep the test fast.
    monkeypatch.setattr(report.experiments, "time_domain", lambda: None)
    monkeypatch.setattr(report.experiments, "real_robot", lambda: None)
    monkeypatch.setattr(report.experiments, "robustness", lambda progress=None: {})
    monkeypatch.setattr(report, "_time_domain_figures", lambda td: ({}, ()))
    monkeypatch.setattr(report, "_real_robot_figures", lambda rr: {})
    with pytest.raises(ReportError, match="typst"):
        report.build_report(out)
    assert list(tmp_path.iterdir()) == [], "a failed build left files behind"


def test_typst_source_escapes_text():
    cmp = compare(5.0)
    src = report.typst_source(
        {k: f"{k}.svg" for k in ("bode", "reduction", "step", "noise", "sweep")},
        evaluate_claims(5.0),
        cmp,
        RobotParams(),
    )
    assert '#"' in src and "#table(" in src
    assert src.count("#figure(") == 5, "without time-domain results only the five figures"
