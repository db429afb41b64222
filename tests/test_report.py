"""The PDF report: opens with the table of every claim, keeps the ledger in full, is atomic."""

from __future__ import annotations

import math
import re
from concurrent.futures import ThreadPoolExecutor

import pytest
import typst
from pypdf import PdfReader

from omr_freq import report
from omr_freq.analysis.frequency import compare
from omr_freq.errors import ReportError
from omr_freq.params import RobotParams
from omr_freq.studies.ren2020.claims import CLAIM_IDS, Claim, evaluate_claims

_FIGS = ("bode", "reduction", "step", "noise", "sweep")
_FRONT_HEADER = "The paper's claims at a glance"


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The full report, and the typst source it was compiled from."""
    out = tmp_path_factory.mktemp("rep") / "omr_freq_report.pdf"
    msgs: list[str] = []
    sources: list[str] = []
    original = report.typst_source

    def keep(*args, **kwargs):
        sources.append(original(*args, **kwargs))
        return sources[-1]

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(report, "typst_source", keep)
        report.build_report(out, progress=msgs.append)
    return out, msgs, sources[0]


@pytest.fixture(scope="module")
def cmp():
    return compare(5.0)


def _pages(path) -> list[str]:
    # typst sets apostrophes as typographic quotes; compare with the plain ones of the source.
    return [(p.extract_text() or "").replace("\u2019", "'") for p in PdfReader(path).pages]


def _text(path) -> str:
    return "\n".join(_pages(path))


def _fake_claims() -> list[Claim]:
    """Three claims, one per verdict; the last leaves the front-table fields empty."""
    return [
        Claim(
            id="fig5-lowest-hf-attenuation",  # shown in a section this source contains
            source="Fig. 5",
            statement="A long statement. Its second sentence.",
            measured={"bandwidth_teso": 2.5, "ratio_x": 3.0, "gain_03": 125.0},
            units={"bandwidth_teso": "rad/s", "ratio_x": "1", "gain_03": "1/s^3"},
            threshold="a rule",
            verdict="holds",
            explanation="Because it is so. More detail follows.",
            summary="one line",
            paper_value="> 60 %",
            our_value="66.7 %",
        ),
        Claim(
            id="fig6-no-posture-peaking",  # its section needs the time-domain results
            source="Fig. 6",
            statement="Peaking vanishes.",
            verdict="partly",
            explanation="Only one part holds. Details.",
            summary="no peaking",
            paper_value="none",
            our_value="10 N",
        ),
        Claim(
            id="zz-unlisted",
            source="Sec. 9 (an invented claim)",
            statement="First sentence of the paper's words, e.g. SESO wins. Not this one.",
            measured={f"q{i}": float(i) for i in range(13)},  # long: typeset in two halves
            units={f"q{i}": "m" for i in range(13)},
            verdict="fails",
            explanation="It fails for Fig. 3 reasons. Not in the table.",
        ),
    ]


def _front(src: str) -> str:
    start = src.index(_FRONT_HEADER)
    return src[start : src.index("#pagebreak", start)]


def _rows(front: str) -> list[str]:
    return [ln for ln in front.splitlines() if ln.lstrip().startswith("[#link(<claim-")]


def _fake_source(cmp, claims) -> str:
    return report.typst_source({k: f"{k}.svg" for k in _FIGS}, claims, cmp, RobotParams())


def _rgb(hexcolor: str) -> tuple[int, int, int]:
    return tuple(int(hexcolor[i : i + 2], 16) for i in (1, 3, 5))  # type: ignore[return-value]


def test_front_table_has_one_row_per_claim_in_order_with_verdict_colours(cmp):
    claims = _fake_claims()
    src = _fake_source(cmp, claims)
    front = _front(src)
    assert src.index(_FRONT_HEADER) < src.index("= Robot parameters"), "front table not first"
    rows = _rows(front)
    assert [re.search(r"<claim-([^>]+)>", r).group(1) for r in rows] == [c.id for c in claims]
    fills = [
        _rgb(re.search(r'table\.cell\(fill: rgb\("(#[0-9a-f]{6})"\)', r).group(1)) for r in rows
    ]
    (gr, gg, gb), (ar, ag, ab), (rr, rg, rb) = fills
    assert gg > gr and gg > gb, f"holds is not green: {fills[0]}"
    assert ar > ab and ag > ab and ar >= ag, f"partly is not amber: {fills[1]}"
    assert rr > rg and rr > rb, f"fails is not red: {fills[2]}"
    for row, c in zip(rows, claims, strict=True):
        assert f"[{c.verdict}]" in row


def test_front_table_fields_and_fallbacks(cmp):
    claims = _fake_claims()
    rows = _rows(_front(_fake_source(cmp, claims)))
    full, partial, empty = rows
    assert '"one line"' in full and '"> 60 %"' in full and '"66.7 %"' in full
    assert '"Because it is so."' in full and "More detail" not in full, "why = first sentence"
    # Page: the section that shows the claim where the document has it, else the ledger entry.
    assert "locate(<fig-bode>)" in full
    assert "locate(<claim-fig6-no-posture-peaking>)" in partial, "absent section: ledger"
    assert "locate(<claim-zz-unlisted>)" in empty
    # Empty summary: the statement's first sentence; empty numbers: a dash.
    assert '"First sentence of the paper\'s words, e.g. SESO wins."' in empty
    assert "Not this one" not in empty and empty.count('"—"') == 2
    assert '"It fails for Fig. 3 reasons."' in empty


def test_ledger_appendix_tables_the_measured_values(cmp):
    claims = _fake_claims()
    src = _fake_source(cmp, claims)
    ledger = src[src.index("<ledger>") :]
    for c in claims:
        assert f"<{report.claim_label(c.id)}>" in ledger
    assert '[#"bandwidth_teso"], [#"2.5"], [#"rad/s"]' in ledger
    assert '[#"ratio_x"], [#"3"], [#"–"]' in ledger, "a pure number: a dash"
    assert '[#"gain_03"], [#"125"], [#"1/s³"]' in ledger, "the declared unit, typeset"
    # Thirteen values: two halves of seven rows, q0 beside q7, the last row half empty.
    assert '[#"q0"], [#"0"], [#"m"], [#"q7"], [#"7"], [#"m"]' in ledger
    assert '[#"q6"], [#"6"], [#"m"], [#""], [], []' in ledger
    assert "table.vline(x: 3" in ledger
    assert "key = value" not in ledger and "bandwidth_teso = " not in ledger


def test_small_report_compiles_and_opens_with_the_table(cmp, tmp_path):
    claims = _fake_claims()
    for k in _FIGS:
        (tmp_path / f"{k}.svg").write_text(
            '<svg xmlns="http://www.w3.org/2000/svg" width="40" height="20"/>', encoding="utf-8"
        )
    (tmp_path / "r.typ").write_text(_fake_source(cmp, claims), encoding="utf-8")
    pdf = tmp_path / "r.pdf"
    typst.compile(str(tmp_path / "r.typ"), output=str(pdf), root=str(tmp_path))
    pages = _pages(pdf)
    first = re.sub(r"-\s+", "-", pages[0])  # ids break across lines after their hyphens
    assert _FRONT_HEADER in first and "the paper says" in first
    positions = [first.index(c.id) for c in claims]
    assert positions == sorted(positions), "front-table rows out of ledger order"
    text = "\n".join(pages)
    assert text.index(_FRONT_HEADER) < text.index("Robot parameters")
    # The page column of the claim shown in the Bode figure names the figure's page.
    bode_page = next(i for i, t in enumerate(pages, 1) if "Bode diagrams of" in t)
    row = first[positions[0] : positions[1]]
    assert row.split()[-1] == str(bode_page), f"row {row!r} does not end with page {bode_page}"


@pytest.mark.parametrize(
    ("text", "first"),
    [
        ("One. Two.", "One."),
        ("As Fig. 5 shows, it holds. Then more.", "As Fig. 5 shows, it holds."),
        ("A gain of 8.3 x. Next.", "A gain of 8.3 x."),
        ("Both, e.g. SESO and RESO, win. B.", "Both, e.g. SESO and RESO, win."),
        ("no capital after. the end", "no capital after. the end"),
        ("Eqs. (33)-(36) match.  (Then) a note.", "Eqs. (33)-(36) match."),
        ("", ""),
    ],
)
def test_first_sentence(text, first):
    assert report.first_sentence(text) == first


@pytest.mark.parametrize(
    ("unit", "text"),
    [("1", "–"), ("dB", "dB"), ("1/s^3", "1/s³"), ("deg", "°"), ("N m/s", "N m/s")],
)
def test_unit_text(unit, text):
    assert report.unit_text(unit) == text


def test_every_ledger_claim_names_where_it_is_shown():
    missing = [cid for cid in CLAIM_IDS if cid not in report.SHOWN_IN]
    assert not missing, f"add these claims to report.SHOWN_IN: {missing}"


def test_report_opens_with_the_claims_table(built):
    path, msgs, src = built
    assert msgs, "no progress messages"
    claims = evaluate_claims(5.0)
    front = _front(src)
    rows = _rows(front)
    ids = [re.search(r"<claim-([^>]+)>", r).group(1) for r in rows]
    assert ids == [report.claim_label(c.id)[len("claim-") :] for c in claims]
    # Each row's verdict cell shows the claim's verdict; one fill per verdict, distinct ones.
    cell = re.compile(
        r'table\.cell\(fill: (rgb\("#[0-9a-f]{6}"\))\)\[#text\(fill: [^)]*\)[^[]*\[(\w+)\]'
    )
    fills: dict[str, set[str]] = {}
    for row, c in zip(rows, claims, strict=True):
        colour, shown = cell.search(row).groups()
        assert shown == c.verdict, f"{c.id}: front table says {shown}"
        fills.setdefault(shown, set()).add(colour)
    assert all(len(f) == 1 for f in fills.values()), fills
    assert len(set.union(*fills.values())) == len(fills), f"verdicts share a colour: {fills}"
    # Every claim's page points to the section or figure that shows it, all present here.
    labels = set(re.findall(r"<((?:sec|fig)-[A-Za-z0-9_.:-]+)>\n?", src))
    for c in claims:
        assert report.SHOWN_IN[c.id] in labels, f"{c.id}: label {report.SHOWN_IN[c.id]} absent"
        assert f"locate(<{report.SHOWN_IN[c.id]}>)" in front
    pages = _pages(path)
    text = re.sub(r"\s+", " ", "\n".join(pages))
    assert _FRONT_HEADER in pages[0] and "the paper says" in pages[0]
    assert text.index(_FRONT_HEADER) < text.index("Robot parameters")
    for c in claims:
        # The ledger entry's heading carries the id and the verdict.
        assert f"{c.id}: {c.verdict}" in text, f"report lacks '{c.id}: {c.verdict}'"


def test_report_contains_every_chapter(built):
    path, _, _ = built
    text = re.sub(r"\s+", " ", _text(path))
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
    assert "The paper's rivals" in text and "noise against peaking" in text
    from omr_freq.studies.rivals.claims import RIVAL_CLAIM_IDS

    for cid in RIVAL_CLAIM_IDS:
        assert cid in text, f"rival claim {cid} missing from the report"
    from omr_freq.studies.arm.claims import ARM_CLAIM_IDS

    assert "A second kind of robot: the two-link arm" in text
    for cid in ARM_CLAIM_IDS:
        assert cid in text, f"arm claim {cid} missing from the report"


def test_headings_skip_no_level(built):
    """No heading of level n + 2 directly under one of level n (typst numbers it 3.0.1), in the
    source the report was compiled from and in the PDF's text."""
    path, _, source = built
    level = 0
    for line in source.splitlines():
        m = re.match(r"(=+) ", line)
        if m:
            assert len(m.group(1)) <= level + 1, f"heading skips a level: {line!r}"
            level = len(m.group(1))
    assert not re.search(r"\b\d+\.0\.\d+ [A-Z]", _text(path)), "a heading numbered x.0.y"


def test_report_has_vector_figures(built):
    path, _, _ = built
    reader = PdfReader(path)
    assert len(reader.pages) >= 4
    # SVG figures are embedded as vector XObjects, not raster images.
    rasters = sum(len(p.images) for p in reader.pages)
    assert rasters == 0, f"{rasters} raster images in the report; figures should be vector"


def test_failed_build_leaves_no_file(tmp_path, monkeypatch):
    out = tmp_path / "r.pdf"
    monkeypatch.setattr(report, "typst_source", lambda *a, **k: "#let x = (\n")  # broken typst
    # The runs are not needed to reach typst: stand-ins keep the test fast.
    monkeypatch.setattr(report.experiments, "time_domain", lambda design=None: None)
    monkeypatch.setattr(report.experiments, "real_robot", lambda design=None: None)
    monkeypatch.setattr(report.experiments, "robustness", lambda progress=None, design=None: {})
    monkeypatch.setattr(report, "_time_domain_figures", lambda td: ({}, ()))
    monkeypatch.setattr(report, "_real_robot_figures", lambda rr: {})
    monkeypatch.setattr(report, "evaluate_claims", lambda progress=None, design=None: ())
    monkeypatch.setattr(report, "loop_chapter", lambda design=None: None)
    monkeypatch.setattr(report, "_loop_figures", lambda loop: {})
    monkeypatch.setattr(report, "arm_results", lambda: None)
    monkeypatch.setattr(report, "_rivals_chapter", lambda design, directory: (None, {}))
    monkeypatch.setattr(report, "default_executor", lambda: ThreadPoolExecutor(1))  # this process
    with pytest.raises(ReportError, match="typst"):
        report.build_report(out)
    assert list(tmp_path.iterdir()) == [], "a failed build left files behind"


def test_typst_source_escapes_text(cmp):
    src = _fake_source(cmp, evaluate_claims(5.0, time_domain=False))
    assert '#"' in src and "#table(" in src
    assert src.count("#figure(") == 5, "without time-domain results only the five figures"


def test_frequency_claims_fill_the_front_table_with_closed_form_numbers():
    wo = 5.0
    by_id = {c.id: c for c in evaluate_claims(wo, time_domain=False)}
    assert len(by_id) == 6, f"the frequency-domain claims: {sorted(by_id)}"
    for c in by_id.values():
        assert c.summary and c.paper_value and c.our_value, f"{c.id}: empty front-table field"
        why = report.first_sentence(c.explanation)
        assert why and why != c.explanation, f"{c.id}: no one-sentence why before the details"
    # |wo/(s + wo)|^k at s = 10j wo is 101^(-k/2): 20.04 k dB of attenuation.
    att = {k: 10 * k * math.log10(101) for k in (1, 2, 3)}
    assert by_id["fig5-lowest-hf-attenuation"].our_value == (
        f"SESO {att[1]:.1f}, RESO {att[2]:.1f}, TESO {att[3]:.1f} dB at 10 wo"
    )
    # The -3 dB frequency of (wo/(s + wo))^k is wo sqrt(2^(1/k) - 1).
    bw = {k: wo * math.sqrt(2 ** (1 / k) - 1) for k in (1, 2, 3)}
    assert by_id["bandwidth-ordering"].our_value == (
        f"SESO {bw[1]:.2f}, RESO {bw[2]:.2f}, TESO {bw[3]:.2f} rad/s"
    )
    # Lag k atan(omega/wo): SESO (k = 1) removes 1 - 1/3 of TESO's (k = 3).
    assert by_id["fig5-phase-lag-reduction"].our_value.startswith(f"{100 * (1 - 1 / 3):.1f} %")
    assert by_id["eq15-seso-poles"].our_value == f"poles {-wo:.4g}, {-wo:.4g} rad/s"


def test_noise_chapters_state_the_ledgers_verdicts(built):
    """The noise sections list the sensor cases primary first and quote the ledger's verdicts,
    not a verdict typed into the prose; the sweeps' caption names what was refused."""
    from omr_freq.studies.ren2020.claims_noise import SENSORS

    _, _, src = built
    by_id = {c.id: c for c in evaluate_claims(5.0)}
    sec = src[src.index("<sec-equal-noise>\n") : src.index("<sec-sampled>\n")]  # the headings
    cases = re.findall(r'^\+ #"([^"]*)"', sec, flags=re.MULTILINE)
    assert len(cases) == len(SENSORS) and "(primary)" in cases[0], cases
    assert "the paper's arrangement" in cases[0] and all("a variant" in c for c in cases[1:])
    for cid, where in (("equal-noise-advantage", sec), ("seso-noise-drawback", src),
                       ("remark1-lower-gains", src), ("tables-realistic-robot", src),
                       ("theorem2-bound", src)):  # fmt: skip
        v = by_id[cid].verdict
        assert re.search(rf"{cid}`?\)?: \"?#text\(fill: [^\[]*\[{v}\]", where), f"{cid} ({v})"
    assert "bought with noise" not in src and "30-40 samples" not in src
    end = src.index(" <fig-sweeps>\n")
    caption = src[src.rindex("#figure", 0, end) : end]
    assert "ratio" in caption and ("refused" in caption) == ("unstable" in caption)


def _ledger_key_columns_removed(text: str, claims) -> str:
    """The PDF's text without the measured names of the ledger's tables (contracts, shown as
    they are), so what remains is prose, headings and typeset tables."""
    for key in sorted({k for c in claims for k in c.measured}, key=len, reverse=True):
        text = text.replace(key, " ")
    return text


def test_report_reads_like_a_paper(built):
    """No doubled words, no plain-text symbols (F^, wo) outside the ledger's measured names, no
    typst markup leaking as text, and every measured value of the ledger with its unit."""
    path, _, source = built
    text = _text(path)
    claims = evaluate_claims(5.0)
    prose = _ledger_key_columns_removed(text, claims)
    doubled = re.findall(r"\b([a-z]{2,})\s+\1\b", prose)
    assert not doubled, f"doubled words: {sorted(set(doubled))}"
    for raw in ("F^", "#sub[", "#super[", "$", '#"'):
        at = prose.find(raw)
        assert at < 0, f"{raw!r} in the text: ...{prose[max(0, at - 80) : at + 80]}..."
    words = re.findall(r"(?<![\w'])wo(?![\w'])", prose)
    first = prose[max(0, prose.find(" wo") - 80) :][:160]
    assert not words, f"{len(words)} plain 'wo' left, the first at ...{first}..."
    flat = re.sub(r"\s+", "", text)
    for c in claims:
        for k, v in c.measured.items():
            shown = re.sub(r"\s+", "", k + f"{v:.5g}" + report.unit_text(c.units[k]))
            assert shown in flat, f"{c.id}: {k} = {v:.5g} {c.units[k]} not shown with its unit"
    # every measured table of the source (the rivals' too): name, value, a non-empty unit
    rows = re.findall(r'\[#"([A-Za-z0-9_]+)"\], \[([^\]]*)\], \[([^\]]*)\]', source)
    assert len(rows) >= sum(len(c.measured) for c in claims), "the ledger's rows are in the source"
    assert all(unit.strip() for _, _, unit in rows), "every measured value has a unit"


# --- one unit per column (issue 16) --------------------------------------------------------------


def _cells(line: str) -> list[str]:
    """The top-level ``[...]`` cells of one typst table line, as plain text (math and strings
    unwrapped)."""
    out, depth, cur = [], 0, ""
    for ch in line:
        if ch == "[":
            depth += 1
            if depth == 1:
                cur = ""
                continue
        elif ch == "]":
            depth -= 1
            if depth == 0:
                out.append(re.sub(r'#"|"|\$', "", cur).replace("\\/", "/"))
                continue
        if depth >= 1:
            cur += ch
    return out


def _parsed(table: str) -> tuple[list[str], list[list[str]]]:
    lines = [ln.strip() for ln in table.splitlines()]
    header = _cells(next(ln for ln in lines if ln.startswith("table.header(")))
    rows = [_cells(ln) for ln in lines if ln.startswith("[") and not ln.startswith("table")]
    return header, [r for r in rows if len(r) == len(header)]


_UNIT = re.compile(r"\(([^()]*(?:\([^()]*\))?[^()]*)\)$")
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?|–")


def _numeric_columns(header: list[str], rows: list[list[str]]) -> list[int]:
    return [j for j in range(len(header)) if all(_NUMBER.fullmatch(r[j]) for r in rows)]


def test_frequency_table_has_one_unit_per_column(cmp):
    header, rows = _parsed(report._frequency_table(cmp))
    assert len(rows) == len(cmp.observers), f"rows: {rows}"
    numeric = _numeric_columns(header, rows)
    assert len(numeric) == len(header) - 1, f"non-numeric columns in {header} / {rows}"
    for j in numeric:  # the unit in the heading, a bare number in every cell
        assert _UNIT.search(header[j]), f"column {header[j]!r} names no unit"
    units = {_UNIT.search(header[j]).group(1) for j in numeric}  # type: ignore[union-attr]
    assert {"N/m", "N s/m"} <= units, f"the noise gain's two units are not columns: {units}"
    for r in rows:  # each observer's noise gain in exactly one of the two columns
        gains = [r[j] for j in numeric if "noise gain" in header[j]]
        assert sorted(g == "–" for g in gains) == [False, True], f"{r[0]}: {gains}"


def test_noise_gain_of_an_unknown_unit_is_refused():
    with pytest.raises(ReportError, match="'N' has no column"):
        report._noise_gain_cells(1.0, "N")


def test_bounds_table_gives_each_row_its_unit():
    from omr_freq.analysis.stability import BoundCheck

    win = ((0.0, 1.0),) * 2
    checks = [
        BoundCheck("theorem1", "a", ("x~1_x", "x~2_x"), (1.0, 2.0), (0.5, 3.0), win),  # m/s
        BoundCheck("theorem2", "b", ("e_theta", "e'_theta"), (1.0, 2.0), (0.9, 1.0), win),  # rad
        BoundCheck("derived", "c", ("e_x", "e'_x"), (1.0, 2.0), (0.9, 1.0), win),  # m
    ]
    header, rows = _parsed(report._bounds_table(checks))
    numeric = _numeric_columns(header, rows)
    assert [header[j] for j in numeric] == ["observed", "bound", "ratio"], header
    for j in numeric:  # no unit in the heading: each row says its own
        assert not _UNIT.search(header[j]), f"column {header[j]!r} carries a unit"
    q = header.index("worst quantity")
    assert [_UNIT.search(r[q]).group(1) for r in rows] == ["m/s", "rad", "m"], rows  # type: ignore[union-attr]


@pytest.mark.parametrize(
    "quantity, unit",
    [
        ("x~1_x", "m"),
        ("x~2_y", "m/s"),
        ("e_theta", "rad"),
        ("e'_theta", "rad/s"),
        ("e'_q2", "rad/s"),
    ],
)
def test_quantity_unit(quantity, unit):
    assert report._quantity_unit(quantity) == unit


def test_quantity_of_no_known_unit_is_refused():
    with pytest.raises(ReportError, match="no unit is known for the bounded quantity 'F_x'"):
        report._quantity_unit("F_x")


def test_pid_table_has_one_unit_per_column():
    header, _ = _parsed(report._pid_table([["TESO", "1", "2", "3", "1"]]))
    assert [_UNIT.search(h).group(1) for h in header[1:4]] == ["N/(m·s)", "N/m", "N s/m"], header  # type: ignore[union-attr]


def test_unit_tables_compile(cmp):
    from omr_freq.analysis.stability import BoundCheck

    bc = BoundCheck("theorem1", "a", ("x~1_x", "x~2_x"), (1.0, 2.0), (0.5, 3.0), ((0.0, 1.0),) * 2)
    src = report._frequency_table(cmp) + report._bounds_table([bc])
    src += report._pid_table([["TESO", "1", "2", "3", "1"]])
    typst.compile(src.encode(), format="svg")


def test_a_failed_build_stops_the_rivals_worker(tmp_path, monkeypatch):
    import time

    from omr_freq.campaigns.runner import default_executor

    started = []

    def start(design, directory):
        started.append(default_executor().submit(time.sleep, 60))
        return started[0]

    def fail(*args, **kwargs):
        raise ReportError("a chapter failed")

    monkeypatch.setattr(report, "_start_rivals", start)
    monkeypatch.setattr(report, "_build", fail)
    t0 = time.perf_counter()
    with pytest.raises(ReportError, match="a chapter failed"):
        report.build_report(tmp_path / "r.pdf")
    assert time.perf_counter() - t0 < 30.0
    assert default_executor().submit(sum, [1, 2]).result(timeout=60) == 3  # a pool again


def test_the_rivals_chapter_is_computed_here_when_the_worker_cannot(tmp_path, monkeypatch):
    from concurrent.futures import Future

    from omr_freq.studies.ren2020.design import PAPER_DESIGN

    here = []
    monkeypatch.setattr(report, "_rivals_chapter", lambda d, p: here.append(d) or ("rv", {}))
    broken: Future = Future()
    broken.set_exception(RuntimeError("the worker died"))
    assert report._rivals_here_or_there(broken, PAPER_DESIGN, tmp_path) == ("rv", {})
    assert report._rivals_here_or_there(None, PAPER_DESIGN, tmp_path) == ("rv", {})
    assert here == [PAPER_DESIGN, PAPER_DESIGN]


def test_a_design_pickle_cannot_send_stays_in_this_process(tmp_path):
    from dataclasses import replace

    from omr_freq.params import RobotParams
    from omr_freq.studies.ren2020.design import PAPER_DESIGN

    class LocalRobot(RobotParams):  # defined in a function: pickle cannot find it
        pass

    design = replace(PAPER_DESIGN, robot=LocalRobot())
    assert report._start_rivals(design, tmp_path) is None
