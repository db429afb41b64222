"""The PDF report: assembles derivations, figures and the claims ledger into typst, compiles to PDF.

The report opens with one table of every claim (the paper's words and number, ours, the verdict,
why, and the page that shows it, through :data:`SHOWN_IN`) and ends with the ledger in full, every
measured value typeset as a table. The runs it shows come from :mod:`omr_freq.experiments`.

It computes nothing of its own: every number comes from :mod:`omr_freq.claims`,
:mod:`omr_freq.frequency` and :mod:`omr_freq.symbolic`, every picture from :mod:`omr_freq.figures`.
The PDF is compiled in a temporary folder and moved into place only when complete.
"""

from __future__ import annotations

import datetime as _dt
import importlib.metadata
import math
import pickle
import platform
import re
import subprocess
import tempfile
import textwrap
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Future
from pathlib import Path
from types import MappingProxyType

import numpy as np
from matplotlib.figure import Figure

from omr_freq import figures, figures_rivals
from omr_freq.analysis import metrics
from omr_freq.analysis.frequency import FrequencyComparison, compare, sweep_wo
from omr_freq.analysis.margins import LoopMargins
from omr_freq.analysis.noise import EqualNoiseComparison, SensorModel
from omr_freq.analysis.stability import THEOREM1_DERIVATION, THEOREM2_DERIVATION, BoundCheck
from omr_freq.campaigns.montecarlo import CampaignResult
from omr_freq.campaigns.runner import abandon, default_executor
from omr_freq.errors import ReportError
from omr_freq.io import atomic_path, check_writable
from omr_freq.ledger import DIMENSIONLESS
from omr_freq.models.arm import ARM_CHANNELS, nominal_inertia
from omr_freq.observers.discrete import TsSweep
from omr_freq.params import CHANNELS, OBSERVERS, RobotParams
from omr_freq.sim.wrappers import SimulationResult
from omr_freq.studies.arm.results import ArmResults, arm_results
from omr_freq.studies.arm.scenarios import ARM_SCENARIO_NAMES, arm_scenario
from omr_freq.studies.ren2020 import experiments
from omr_freq.studies.ren2020.claims import Claim, evaluate_claims
from omr_freq.studies.ren2020.claims_loop import LoopChapter, loop_chapter
from omr_freq.studies.ren2020.claims_noise import LOOP as NOISE_LOOP
from omr_freq.studies.ren2020.claims_noise import PRIMARY as NOISE_PRIMARY
from omr_freq.studies.ren2020.claims_noise import SAME_N as NOISE_SAME_N
from omr_freq.studies.ren2020.claims_noise import SEC4_LOOP, metric_groups, metric_winners
from omr_freq.studies.ren2020.claims_noise import SENSORS as NOISE_SENSORS
from omr_freq.studies.ren2020.claims_noise import TS_S as NOISE_TS_S
from omr_freq.studies.ren2020.claims_time import PAPER_TABLE2, PAPER_TABLE3
from omr_freq.studies.ren2020.design import PAPER_DESIGN, RobotDesign, resolve_design
from omr_freq.studies.ren2020.experiments import RealRobotResults, TimeDomainResults
from omr_freq.studies.ren2020.robustness import INDICES, summary_dict, win_fraction
from omr_freq.studies.ren2020.scenarios import SCENARIOS
from omr_freq.studies.ren2020.sensitivity import REALISTIC, Sweep
from omr_freq.studies.rivals.comparison import TRACKING_CASES
from omr_freq.studies.rivals.results import RivalsResults, rivals
from omr_freq.symbolic.derivation import derive, to_typst
from omr_freq.threads import one_blas_thread

__all__ = [
    "SHOWN_IN",
    "build_report",
    "claim_label",
    "first_sentence",
    "typst_source",
    "unit_text",
]

_CITATION = (
    'Ren, Ding, Ma, "A structure-improved extended state observer based control with '
    'application to an omnidirectional mobile robot", ISA Transactions 2020'
)
_ACCURACY_RUNS = 20  # draws per pair of each campaign re-run against a tight reference
_PKGS = ("omr_freq", "control", "numpy", "scipy", "sympy", "matplotlib", "typst")


def _s(text: object) -> str:
    """Plain text as a typst string expression (no markup interpretation)."""
    t = str(text).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    return f'#"{t}"'


# Plain prose -> typst markup: the symbols of the paper as math, the rest as literal text.
_GREEK = ("alpha", "beta", "gamma", "delta", "zeta", "theta", "lambda", "mu", "rho", "sigma",
          "tau", "omega", "pi")  # fmt: skip
_NAMED = {
    "wo": "omega_o",
    "wc": "omega_c",
    "w0": "w_0",
    "Ts": "T_s",
    "Kp": "K_p",
    "Kd": "K_d",
    "kp": "k_p",
    "kd": "k_d",
    "kp0": "k_(p 0)",
    "kd0": "k_(d 0)",
    "inf": "infinity",
    "Ki": "K_i",
    "kp_max": 'k_(p "max")',
    "kp_min": 'k_(p "min")',
    "kd_max": 'k_(d "max")',
    "kd_min": 'k_(d "min")',
}
_FUNCS = ("sqrt", "floor", "atan", "max", "min", "sup", "lim", "exp", "log", "sin", "cos",
          "det")  # fmt: skip
_SYMBOL = re.compile(
    r"(?P<index>\b(?:IAE|MAE|RMS)(?:_xy|_x|_y|_theta|xy|theta)\b)"
    r"|(?P<hatx>(?<![A-Za-z])x\^(?P<hk>\d)(?![\d.]))"
    r"|(?P<hat>(?<![A-Za-z])(?:F\^|[A-Za-z]\^(?![\w(])))"
    r"|(?P<tilde>(?<![A-Za-z])[A-Za-z]~(?P<tk>\d?))"
    r"|(?P<prime>(?<![A-Za-z'])[A-Za-z]'(?:_(?:xy|theta|[A-Za-z0-9]+))?(?![A-Za-z]))"
    r"|(?P<sub>\b(?:" + "|".join(_GREEK) + r"|[A-Za-z])_[A-Za-z0-9]+\b)"
    r"|(?P<bnn>\bb\d\d\b)"
    r"|(?P<xhat>\b[a-z]hat_\d+\b)"
    r"|(?P<named>\b(?:" + "|".join(sorted(_NAMED, key=len, reverse=True)) + r")\b)"
    r"|(?P<greek>\b(?:" + "|".join(_GREEK) + r")\b)"
)
_ATOM = re.compile(
    r"(?P<sym>" + _SYMBOL.pattern + r")"
    r"|(?P<func>\b(?:" + "|".join(_FUNCS) + r")\b)"
    r"|(?P<num>\d+(?:\.\d+)?)"
    r"|(?P<op><=|>=|->|!=|\+-|[-+*/^=<>|()\[\]])"
    r"|(?P<letter>(?<![A-Za-z0-9_'])(?<!\d )[A-Za-z](?![A-Za-z0-9_']))"  # not a unit after a number
    r"|(?P<space>[ ]+)"
)


def _subscript(sub: str) -> str:
    """A subscript as typst math: ``xy`` -> ``(x y)``, ``max`` -> ``"max"``, ``1j`` -> ``(1 j)``."""
    if sub in ("xy", "theta") or len(sub) == 1:
        return "(x y)" if sub == "xy" else sub
    if sub.isalpha():
        return f'"{sub}"'
    return "(" + " ".join(sub) + ")"


def _symbol_math(tok: str) -> str:
    """One symbol of :data:`_SYMBOL` as typst math."""
    m = _SYMBOL.fullmatch(tok)
    assert m is not None
    if m["index"]:
        name, sub = tok[:3], tok[3:].lstrip("_")
        return f'"{name}"_{_subscript(sub)}'
    if m["hatx"]:
        return f"hat(x)_{m['hk']}"
    if m["hat"]:
        return f"hat({tok[0]})"
    if m["tilde"]:
        return f"tilde({tok[0]})" + (f"_{m['tk']}" if m["tk"] else "")
    if m["prime"]:
        base, _, sub = tok.partition("_")
        return base + (f"_{_subscript(sub)}" if sub else "")
    if m["sub"]:
        name, sub = tok.split("_", 1)
        return f"{name}_{_subscript(sub)}"
    if m["xhat"]:
        return f"hat({tok[0]})_({tok.split('_')[1]})"
    if m["bnn"]:
        return f"b_({tok[1:]})"
    if m["named"]:
        return _NAMED[tok]
    return tok  # a Greek letter's name is its typst symbol


def _balanced(run: str) -> bool:
    depth = 0
    for ch in run:
        depth += {"(": 1, "[": 1, ")": -1, "]": -1}.get(ch, 0)
        if depth < 0:
            return False
    return depth == 0 and run.count("|") % 2 == 0


def _without_trailing_unit(run: list[tuple[str, str]], lo: int, hi: int) -> int:
    """``hi`` before a trailing parenthesis of letters, numbers and slashes alone (a unit:
    ``(m s)``, ``(1/s)``), which stays text; ``hi`` itself otherwise."""
    if hi - lo < 3 or run[hi - 1][1] != ")":
        return hi
    j, letters = hi - 2, False
    while j > lo and run[j][1] != "(":
        if run[j][0] not in ("letter", "space", "num") and run[j][1] != "/":
            return hi
        letters |= run[j][0] == "letter"
        j -= 1
    if run[j][1] != "(" or j == lo or not letters:
        return hi
    while j > lo and run[j - 1][0] == "space":
        j -= 1
    return j


def _run_math(tokens: list[tuple[str, str]]) -> str:
    """A run of math tokens as one typst equation."""
    out = []
    for i, (kind, tok) in enumerate(tokens):
        call = i + 1 < len(tokens) and tokens[i + 1][1] == "("
        if kind == "sym":  # a space before "(": x_i(t) would read as x_(i(t)), hat(F)(0) as a call
            out.append(_symbol_math(tok) + (" " if call else ""))
        elif kind == "func":
            out.append(
                tok if call and tok in ("sqrt", "floor") else "√" if tok == "sqrt" else f'"{tok}"'
            )
        elif kind == "op":
            out.append({"/": "\\/", "*": " dot "}.get(tok, tok))
        else:
            out.append(tok)
    return "$" + "".join(out) + "$"


def _tx(text: object) -> str:
    """Plain prose as typst markup: runs of the paper's symbols, numbers and operators (``F^``,
    ``wo``, ``e_f``, ``IAE_xy``, ``theta``, ``(lambda + wo)^2``) as inline math, the rest as
    literal text (:func:`_s`)."""
    text = str(text)
    parts: list[str] = []
    plain: list[str] = []
    pos = 0
    while pos < len(text):
        run: list[tuple[str, str]] = []
        end = pos
        while end < len(text) and (m := _ATOM.match(text, end)) is not None and m.end() > end:
            run.append((m.lastgroup if m.lastgroup in ("sym", "func", "num", "op", "letter",
                                                       "space") else "sym", m.group()))  # fmt: skip
            end = m.end()
        if not run:
            plain.append(text[pos])
            pos += 1
            continue
        # trim spaces and dangling operators at both ends; math only where a symbol anchors it
        lo, hi = 0, len(run)
        while lo < hi and (run[lo][0] == "space" or run[lo][1] in ")]=^/*<>"):
            lo += 1
        while hi > lo and (run[hi - 1][0] == "space" or run[hi - 1][1] in "([=-+^/*<>"):
            hi -= 1
        hi = _without_trailing_unit(run, lo, hi)
        body = run[lo:hi]
        src = "".join(t for _, t in body)
        if any(k == "sym" for k, _ in body) and _balanced(src):
            plain.append("".join(t for _, t in run[:lo]))
            parts += [_s("".join(plain)), _run_math(body)]
            plain = ["".join(t for _, t in run[hi:])]
        else:  # no anchor, or unbalanced: the symbols alone become math
            for k, t in run:
                if k == "sym":
                    parts += [_s("".join(plain)), f"${_symbol_math(t)}$"]
                    plain = []
                else:
                    plain.append(t)
        pos = end
    parts.append(_s("".join(plain)))
    return "".join(p for p in parts if p != '#""')


def _prose(text: str) -> str:
    """Wrapped plain text as typst paragraphs: single newlines fold, blank lines separate."""
    paras = [" ".join(p.split()) for p in text.split("\n\n") if p.strip()]
    return "\n\n".join(_tx(p) for p in paras)


def _cell(text: object) -> str:
    """A table cell of prose (typeset, :func:`_tx`)."""
    return f"[{_tx(text)}]"


def _key_cell(text: object) -> str:
    """A table cell shown literally (a measured name: a contract, not prose)."""
    return f"[{_s(text)}]"


def _num(x: float, digits: int = 4) -> str:
    return f"{x:.{digits}g}"


def _index_name(key: str) -> str:
    """A tracking index as the prose names it: ``iae_xy`` -> IAE_xy (typeset by :func:`_tx`)."""
    name, _, axes = key.partition("_")
    return f"{name.upper()}_{axes}"


def _index_head(key: str) -> str:
    """A tracking index's column heading with its unit: ``iae_xy`` -> IAE_xy (m s)."""
    return f"{_index_name(key)} ({metrics.UNITS[key]})"


_PLAIN_NUMBER = re.compile(r"-?\d+(?:\.(\d+))?")


def _same_precision(rows: list[list[str]]) -> list[list[str]]:
    """Every column whose cells are all plain decimals (no exponent) written with one number of
    decimals: three significant digits of its smallest value, or fewer if no cell has more
    (columns that would need more than 4 are left as they are)."""
    if not rows:
        return rows
    width = max(len(r) for r in rows)
    out = [list(r) for r in rows]
    for j in range(width):
        cells = [r[j] for r in out if j < len(r)]
        ms = [_PLAIN_NUMBER.fullmatch(str(c)) for c in cells]
        if not all(ms):
            continue
        values = [abs(float(c)) for c in cells]
        has = max(len(m.group(1) or "") for m in ms)  # type: ignore[union-attr]
        small = min((v for v in values if v > 0), default=1.0)
        d = min(has, max(0, 2 - math.floor(math.log10(small))))  # 3 digits of the smallest
        if d > 4:  # values too small for fixed decimals keep their significant digits
            continue
        for r in out:
            if j < len(r):
                r[j] = f"{float(r[j]):.{d}f}"
    return out


def _table(
    header: Sequence[str],
    rows: Iterable[Sequence[str]],
    columns: str | None = None,
    raw: bool = False,
) -> str:
    cols = columns or f"{len(header)}"
    cells = ", ".join(_cell(h) for h in header)
    body = []
    if not raw:
        rows = _same_precision([list(r) for r in rows])
    for row in rows:
        body.append(", ".join(f"[{c}]" if raw else _cell(c) for c in row))
    return (
        f"#table(columns: {cols}, inset: 4pt, stroke: 0.4pt + gray,\n"
        f"  table.header({cells}),\n  " + ",\n  ".join(body) + ")\n"
    )


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for p in _PKGS:
        try:
            out[p] = importlib.metadata.version(p)
        except importlib.metadata.PackageNotFoundError:
            out[p] = "not installed"
    return out


def _git(*args: str) -> str:
    here = Path(__file__).resolve().parent
    done = subprocess.run(["git", *args], cwd=here, check=True, capture_output=True, text=True,
                          timeout=10)  # fmt: skip
    return done.stdout.strip()


def _commit() -> str:
    try:
        sha = _git("rev-parse", "--short=12", "HEAD")
        dirty = _git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.SubprocessError):
        return "unknown (not built from a git checkout)"
    return f"{sha}{' with uncommitted changes' if dirty else ''}"


_VERDICT_COLORS = {  # (text, cell fill): dark text on a light fill stays legible in print
    "holds": ('rgb("#116329")', 'rgb("#dafbe1")'),
    "partly": ('rgb("#7d4e00")', 'rgb("#fff1c2")'),
    "fails": ('rgb("#a40e26")', 'rgb("#ffdcd7")'),
}


def _verdict_mark(v: str) -> str:
    return f'#text(fill: {_VERDICT_COLORS[v][0]}, weight: "bold")[{v}]'


def _verdict_cell(v: str) -> str:
    return f"table.cell(fill: {_VERDICT_COLORS[v][1]})[{_verdict_mark(v)}]"


#: Where the report shows each claim: claim id -> typst label of the section or figure. A claim
#: not listed here, or whose section a build leaves out, points to its ledger entry instead.
SHOWN_IN: Mapping[str, str] = MappingProxyType({
    "fig5-lowest-hf-attenuation": "fig-bode",
    "fig5-phase-lag-reduction": "fig-reduction",
    "bandwidth-ordering": "sec-frequency",
    "eq15-seso-poles": "sec-derivation-seso",
    "eq33-36-disturbance-tfs": "sec-derivations",
    "fig6-no-posture-peaking": "fig-est_peaking-posture",
    "fig7-seso-almost-no-peaking": "fig-est_peaking-velocity",
    "fig6-7-faster-convergence": "sec-estimation",
    "fig8-accuracy-50pct": "fig-est_sinusoid",
    "fig9-stochastic": "fig-est_stochastic",
    "theorem1-bound": "sec-theorems",
    "theorem2-bound": "sec-theorems",
    "table2-circle": "sec-tracking",
    "table3-square": "sec-tracking",
    "npd-contribution": "sec-tracking",
    "fig11-teso-initial-peaking": "fig-dist_circle",
    "fig12-square-corners": "fig-err_square",
    "remark1-lower-gains": "sec-noise",
    "tables-realistic-robot": "sec-sampled",
    "seso-noise-drawback": "sec-noise",
    "equal-noise-advantage": "sec-equal-noise",
    "delay-margin-prediction": "sec-loop-delay",
})  # fmt: skip

# Words after which a full stop does not end a sentence ("Fig. 5", "e.g. SESO").
_ABBREVIATIONS = frozenset(
    {"fig", "figs", "eq", "eqs", "sec", "secs", "tab", "ref", "no", "e.g", "i.e", "cf", "vs",
     "approx", "resp"}
)  # fmt: skip
_SENTENCE_END = re.compile(r"[.!?](?=\s+[A-Z(\[])")
_LABEL_DEF = re.compile(r"<((?:sec|fig|claim)-[A-Za-z0-9_.:-]+)>")


def first_sentence(text: str) -> str:
    """The first sentence of ``text`` (all of it if it has one sentence).

    A full stop ends a sentence when whitespace and a capital follow and the word before it is
    not an abbreviation such as "Fig." or "e.g.".
    """
    text = " ".join(text.split())
    for m in _SENTENCE_END.finditer(text):
        word = text[: m.start()].rsplit(" ", 1)[-1].lower()
        if word not in _ABBREVIATIONS:
            return text[: m.end()]
    return text


def _verdict_why(c: Claim) -> str:
    """The verdict, coloured, and the first sentence of the explanation, without saying the
    verdict twice when the explanation opens with it ("Fails: ...", "Holds in ...")."""
    why = first_sentence(c.explanation)
    m = re.match(rf"{c.verdict}\b(:?)\s*", why, flags=re.IGNORECASE)
    if m is None:
        return f"{_verdict_mark(c.verdict)}: {_tx(why)}"
    return f"{_verdict_mark(c.verdict)}{m.group(1)} {_tx(why[m.end() :])}"


def claim_label(claim_id: str) -> str:
    """The typst label of a claim's entry in the ledger appendix."""
    return "claim-" + re.sub(r"[^A-Za-z0-9_-]", "-", claim_id)


def unit_text(unit: str) -> str:
    """A declared unit (:attr:`Claim.units`) as the report prints it: ``"1"`` (a pure number)
    as an en dash, powers as superscripts (``1/s^2`` -> 1/s²), ``deg`` as °."""
    if unit == DIMENSIONLESS:
        return "–"
    out = unit.replace("deg", "°")
    return re.sub(r"\^(-?\d+)", lambda m: m.group(1).translate(_SUPERSCRIPTS), out)


_SUPERSCRIPTS = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _page_ref(label: str) -> str:
    return f'#link(<{label}>)[#text(fill: rgb("#0b4f9c"))[#context locate(<{label}>).page()]]'


def _front_table(claims: Sequence[Claim], labels: frozenset[str]) -> str:
    """One row per claim, in ledger order: what the paper says, its number, ours, the verdict."""
    rows = []
    for c in claims:
        entry = claim_label(c.id)
        shown = SHOWN_IN.get(c.id, entry)
        shown = shown if shown in labels else entry
        claim_cell = (
            f'#link(<{entry}>)[#text(weight: "bold")[{_s(c.id)}]] \\ '
            f"#text(fill: luma(90))[{_s(c.source)}]"
        )
        says = c.summary or first_sentence(c.statement)
        rows.append(
            f"[{claim_cell}], {_cell(says)}, {_cell(c.paper_value or '—')}, "
            f"{_cell(c.our_value or '—')}, {_verdict_cell(c.verdict)}, "
            f"{_cell(first_sentence(c.explanation) or '—')}, [{_page_ref(shown)}]"
        )
    head = ", ".join(
        f"[*{h}*]" for h in ("claim", "the paper says", "paper", "ours", "verdict", "why", "p.")
    )
    return (
        "#[\n#set text(size: 7.5pt)\n#set par(justify: false, leading: 0.5em)\n"
        "#set table.cell(breakable: false)\n"
        "#table(columns: (1.15fr, 1.7fr, 0.85fr, 0.95fr, auto, 2.5fr, auto), inset: 3pt,\n"
        "  stroke: 0.4pt + luma(180), fill: (_, y) => if y == 0 { luma(235) },\n"
        f"  table.header({head}),\n  " + ",\n  ".join(rows) + ")\n]"
    )


def _measured_table(c: Claim) -> str:
    """The measured values of one claim as quantity | value | unit, in two halves if long."""
    items = [(k, _num(v, 5), unit_text(c.units[k])) for k, v in c.measured.items()]
    if not items:
        return "No measured values.\n"
    halves = 2 if len(items) > 10 else 1
    n = -(-len(items) // halves)
    cols = [items[i * n : (i + 1) * n] for i in range(halves)]
    rows = []
    for i in range(n):
        row: list[str] = []
        for col in cols:
            row += list(col[i]) if i < len(col) else ["", "", ""]
        rows.append(row)
    align = ", ".join(["left, right, left"] * halves)
    head = ", ".join(f"[*{h}*]" for h in ("quantity", "value", "unit") * halves)
    body = ",\n  ".join(
        ", ".join(_key_cell(x) if j % 3 == 0 else _cell(x) for j, x in enumerate(row))
        for row in rows
    )
    # A heavier rule between the two halves, so each reads as its own three columns.
    vline = "table.vline(x: 3, stroke: 1.2pt + luma(120)),\n  " if halves == 2 else ""
    return (
        f"#[\n#set text(size: 7.5pt)\n#table(columns: {3 * halves}, align: ({align}), "
        "inset: 3pt,\n  stroke: 0.4pt + luma(180), fill: (_, y) => if y == 0 { luma(235) },\n  "
        f"{vline}table.header({head}),\n  {body})\n]\n"
    )


def _ledger(claims: Sequence[Claim], level: int = 2) -> str:
    """The ledger appendix: each claim in full, its measured values as a table (each under a
    heading of ``level``)."""
    parts = []
    mark = "=" * level
    for c in claims:
        parts.append(
            f"{mark} {_s(c.id)}: {_verdict_mark(c.verdict)} <{claim_label(c.id)}>\n"
            f"*Source:* {_s(c.source)}. *The paper:* {_tx(c.statement)}\n\n"
            f"*Rule:* {_tx((c.threshold or 'none stated').rstrip('.'))}.\n\n"
            f"*Why:* {_tx(c.explanation)}\n\n"
            f"{_measured_table(c)}"
        )
    return (
        "Each claim with its rule, its explanation and every number it measured, in the unit "
        f"the claim declares for it; {unit_text(DIMENSIONLESS)} marks a pure number (a ratio, a "
        "count, a flag with 1 for true).\n\n" + "\n".join(parts)
    )


def _math(expr: object) -> str:
    return f"$ {to_typst(expr)} $"  # type: ignore[arg-type]


def _derivations() -> str:
    parts = []
    for name in OBSERVERS:
        d = derive(name)
        sp_ = d.spec
        real = d.realization_wo
        eqs = " \\ ".join(
            f"dot({to_typst(xh)}) &= {to_typst(eq)}"
            for xh, eq in zip(sp_.estimates, sp_.equations, strict=True)
        )
        parts.append(f"""
== {sp_.title} ({sp_.source}), driven by ${sp_.measured_label}$ <sec-derivation-{name}>
Observer as printed (estimates hat, errors tilde):
$ {eqs} $
Error dynamics $dot(tilde(x)) = A tilde(x) + E dot(F)$ derived from them:
$ A = {to_typst(d.error_A)}, quad E = {to_typst(d.error_E)} $
Characteristic polynomial, general gains and bandwidth gains:
$ det(lambda I - A) = {to_typst(d.char_poly)} = {to_typst(d.char_poly_wo)} $
Disturbance transfer function (compare Eqs. 33-36):
$ hat(F)/F = {to_typst(d.disturbance_tf)} = {to_typst(d.disturbance_tf_wo)} $
Realization from measured signals only, states {_tx(", ".join(map(str, real.states)))},
inputs $[y, tau]$, output $hat(F)$:
$ A_r = {to_typst(real.A)}, quad B_r = {to_typst(real.B)}, quad C_r = {to_typst(real.C)},
  quad D_r = {to_typst(real.D)} $
Measured signal to $hat(F)$ (the noise path) and input to $hat(F)$:
$ hat(F)/Y = {to_typst(d.measurement_tf_wo)}, quad hat(F)/T = {to_typst(d.input_tf_wo)} $
""")
    return "\n".join(parts)


def _noise_claims_text(by_id: Mapping[str, Claim], design: RobotDesign = PAPER_DESIGN) -> str:
    """Remark 1's "lower gains" and the noise drawback at equal wo, from the ledger (evaluated
    for ``design``: its wo and LPD gains are quoted)."""
    loop, sec4_loop = design.lpd(NOISE_LOOP), design.lpd(SEC4_LOOP)
    parts = []
    gains = by_id.get("remark1-lower-gains")
    if gains is not None:
        parts.append(
            f'Remark 1\'s "much lower gains" (ledger, `remark1-lower-gains`): {_verdict_why(gains)}'
        )
    drawback = by_id.get("seso-noise-drawback")
    if drawback is not None:
        m = drawback.measured
        sec4 = f"{NOISE_PRIMARY}_sec4_loop"
        cases = [(k, _sensor_label(k, sensor)) for k, sensor in NOISE_SENSORS.items()]
        cases.append((sec4, f"{_sensor_label(NOISE_PRIMARY, NOISE_SENSORS[NOISE_PRIMARY])}, "
                            "Sec. 4 loop"))  # fmt: skip
        rows = [
            [label, *(_num(m[f"std_F_hat_{o}_{k}"], 3) for o in OBSERVERS),
             _num(m[f"ratio_seso_teso_{k}"], 3)]
            for k, label in cases if f"std_F_hat_seso_{k}" in m
        ]  # fmt: skip
        zeta = m.get(f"min_damping_seso_{sec4}", math.nan)
        head = ["sensors", *(f"{o.upper()}: std F^ (N)" for o in OBSERVERS), "SESO / TESO"]
        parts.append(
            f"In the closed loop (the experiment's LPD, $K_p$ = {loop.Kp:g}, $K_d$ = "
            f"{loop.Kd:g}; $T_s$ = {1e3 * NOISE_TS_S:g} ms; motion-capture position noise "
            f"{1e3 * NOISE_SENSORS[NOISE_PRIMARY].sigma_q_m:g} mm) every observer at $omega_o$ = "
            f"{design.wo:g} rad/s passes this noise into $hat(F)$, for the sensor cases of the "
            "equal-noise comparison (velocity from the filtered position first, the paper's "
            "arrangement) and, last, the primary sensors in the Sec. 4 loop ($K_p$ = "
            f"{sec4_loop.Kp:g}, $K_d$ = {sec4_loop.Kd:g}), where SESO's loop has a pole pair of "
            f"damping ratio {zeta:.3f}: a resonance, not a measure of noise.\n"
            "#[#set text(size: 8pt)\n"
            + _table(head, rows)
            + f"]\nLedger, `seso-noise-drawback`: {_verdict_why(drawback)}"
        )
    return "\n\n".join(parts)


def _params_table(p: RobotParams) -> str:
    rows = [
        ["m", _num(p.m), "kg"], ["Iv", _num(p.Iv), "kg m^2"], ["r", _num(p.r), "m"],
        ["L0", _num(p.L0), "m"], ["I0", _num(p.I0), "kg m^2"], ["b0", _num(p.b0), "N m s/rad"],
        ["kb", _num(p.kb), "V s/rad"], ["kt", _num(p.kt), "N m/A"], ["Ra", _num(p.Ra), "Ohm"],
        ["n", _num(p.n), "-"], ["p0 = n^2 I0/r^2", _num(p.p0, 6), "kg"],
        ["p1 = n^2/r^2 (b0 + kt kb/Ra)", _num(p.p1, 6), "N s/m"],
        ["p2 = n kt/(r Ra)", _num(p.p2, 6), "N/V"],
    ] + [[f"M_{c}", _num(p.M_channel(c), 6), "kg" if c != "theta" else "kg m^2"]
         for c in CHANNELS]  # fmt: skip
    return _table(["parameter", "value", "unit"], rows, columns="(auto, auto, auto)")


def _frequency_table(cmp: FrequencyComparison) -> str:
    rows = []
    for n in cmp.observers:
        r = cmp[n]
        rows.append([
            n.upper(), _num(r.bandwidth, 5), f"{r.hf_slope_db_dec:.2f}",
            f"{r.hf_phase_limit_deg:g}",
            f"{r.phase_at(10 * cmp.wo):.2f}", _num(r.step.rise_time, 4),
            _num(r.step.settling_time, 4), f"{r.step.overshoot_pct:.2f}",
            *_noise_gain_cells(r.noise_hf_gain, r.noise_unit),
        ])  # fmt: skip
    return _table(
        ["observer", "-3 dB bandwidth (rad/s)", "HF slope (dB/dec)", "HF phase limit (deg)",
         f"phase at {10 * cmp.wo:g} rad/s (deg)", "rise 10-90 % (s)", "settling 2 % (s)",
         "overshoot (%)",
         *(f"noise gain |F^/{y}| at 100 wo ({u})" for y, u in _NOISE_GAIN_COLUMNS)],
        rows,
    )  # fmt: skip


#: The noise gain's two columns, one unit each: F^ per metre of posture noise (TESO measures q)
#: and per metre per second of velocity noise (RESO and SESO measure q').
_NOISE_GAIN_COLUMNS: tuple[tuple[str, str], ...] = (("q", "N/m"), ("q'", "N s/m"))


def _noise_gain_cells(gain: float, unit: str) -> list[str]:
    """The noise gain in the column of its unit, an en dash in the other."""
    units = [u for _, u in _NOISE_GAIN_COLUMNS]
    if unit not in units:
        raise ReportError(f"a noise gain in {unit!r} has no column (the columns: {units})")
    return [_num(gain, 4) if u == unit else "–" for u in units]


def _scenario_table() -> str:
    rows = [
        [sc.name, sc.title, sc.source, f"{sc.duration:g}", sc.notes] for sc in SCENARIOS.values()
    ]
    return (
        "#[\n#set text(size: 7.5pt)\n#set par(justify: false)\n"
        + _table(
            ["name", "what", "source", "T (s)", "choices where the paper is silent"],
            rows,
            columns="(auto, 1.2fr, 0.8fr, auto, 2fr)",
        )
        + "]\n"
    )


def _estimation_table(runs: dict[str, dict[str, SimulationResult]]) -> str:
    rows = []
    for name, by_obs in runs.items():
        for obs, r in by_obs.items():
            m = metrics.estimation_indices(r, "x")
            rows.append([
                name, obs.upper(), _num(m["max_abs_estimation_error"], 4),
                _num(m["time_of_max"], 3), _num(m["settling_time"], 3),
                _num(m["rms_estimation_error"], 4),
            ])  # fmt: skip
    return _table(["scenario", "observer", "max |e_f| (N)", "at (s)", "settling (s)",
                   "RMS e_f (N)"], rows)  # fmt: skip


def _matrix_table(runs: dict[tuple[str, str, str], SimulationResult]) -> str:
    rows = []
    for (traj, obs, ctl), r in runs.items():
        m = metrics.tracking_indices(r)
        rows.append([traj, f"{obs.upper()}+{ctl.upper()}"]
                    + [_num(m[k], 4) for k in ("iae_xy", "iae_theta", "mae_xy", "mae_theta",
                                               "peak_voltage")])  # fmt: skip
    return _table(["trajectory", "pair", *(_index_head(k) for k in INDICES), "peak |u| (V)"],
                  rows)  # fmt: skip


def _quantity_unit(quantity: str) -> str:
    """The SI unit of a bounded quantity of :class:`~omr_freq.analysis.stability.BoundCheck`:
    ``"x~1_x"``, ``"e_y"`` -> m, ``"x~2_x"``, ``"e'_y"`` -> m/s; rad and rad/s on theta and
    the arm's joints.

    Raises
    ------
    ReportError
        A quantity whose unit is not known (a new bound needs its unit here).
    """
    kind, sep, channel = quantity.partition("_")
    if not sep or kind not in ("x~1", "x~2", "e", "e'"):
        raise ReportError(f"no unit is known for the bounded quantity {quantity!r}")
    base = "rad" if channel in ("theta", "q1", "q2") else "m"
    return f"{base}/s" if kind in ("x~2", "e'") else base


def _bounds_table(checks: Sequence[BoundCheck]) -> str:
    rows = []
    for c in checks:
        ratios = [
            o / b if b > 0 else float("inf") for o, b in zip(c.observed, c.bound, strict=True)
        ]
        k = int(np.argmax(ratios))
        verdict = "holds" if ratios[k] <= 1 + c.tolerance else "fails"
        q = c.quantities[k]  # the unit in the row: observed and bound are in q's unit
        rows.append([
            _s(c.theorem), _s(c.case), _tx(f"{q} ({_quantity_unit(q)})"),
            _s(_num(c.observed[k], 4)),
            _s(_num(c.bound[k], 4)), _s(f"{ratios[k]:.3f}"), _verdict_mark(verdict),
        ])  # fmt: skip
    return (
        "#[\n#set text(size: 8pt)\n"
        + _table(
            ["bound", "run", "worst quantity", "observed", "bound", "ratio", "verdict"],
            rows,
            raw=True,
        )
        + "]\n"
    )


def _theorem2_steady_text(claim: Claim | None, tolerance: float) -> str:
    """Theorem 2 on the circle with the steady-state f_h, from the ledger (not in the table)."""
    if claim is None or "ratio_circle_steady_f_h" not in claim.measured:
        return ""
    m = claim.measured
    ratio = m["ratio_circle_steady_f_h"]
    mark = _verdict_mark("holds" if ratio <= 1 + tolerance else "fails")
    return (
        _tx(
            f"The circle with the steady-state f_h (sup |F'| on t >= {m['steady_f_h_from_s']:g} s, "
            "after the start-up, instead of over the whole run; E observed from "
            f"{m['steady_window_from_s']:.2f} s on): observed / rho = {ratio:.3f}, "
        )
        + f"{mark}"
        + _tx(
            f"; the derived bound's ratio there is {m['derived_ratio_circle_steady_f_h']:.3f}. "
            "Ledger, theorem2-bound: "
        )
        + _verdict_why(claim)
    )


def _tracking_claims_text(by_id: Mapping[str, Claim]) -> str:
    """The ledger's word on the NPD's share and on the square's corners (Fig. 12)."""
    parts = []
    for cid, what in (
        ("npd-contribution", "What the NPD adds"),
        ("fig12-square-corners", "At the square's corners (the square's tracking errors below)"),
    ):
        c = by_id.get(cid)
        if c is not None:
            parts.append(f"{_tx(what)} (ledger, `{cid}`): {_verdict_why(c)}")
    return "\n\n".join(parts)


def _time_domain_section(
    fig_paths: dict[str, str],
    td: TimeDomainResults,
    captions: Captions,
    by_id: Mapping[str, Claim] | None = None,
) -> str:
    by_id = by_id or {}
    tol = min((c.tolerance for c in td.bounds), default=0.0)
    figs = "\n".join(
        f'#figure(image("{fig_paths[key]}", width: {width}), caption: [{_tx(caption)}]) <fig-{key}>'
        for key, width, caption in captions
    )
    return f"""
= Time domain (Secs. 4.2 and 5)
Every run below is the nonlinear closed loop (robot of Eq. 1 or, for Sec. 4.2, the x channel
alone), integrated by `solve_ivp` (DOP853, rtol 1e-9, atol 1e-10) piece by piece between the
reference's corners, with each observer driven only by measured signals. The scenarios:
{_scenario_table()}
Fig. 9 uses $F_x = C_(11) dot(x) + d_x$ (the unknown part $d_x$ added to the coupling term);
`scenarios.run(..., total="given")` gives the other reading.

== Disturbance estimation (Figs. 6-9) <sec-estimation>
{_estimation_table(td.estimation)}
Settling: $|e_f|$ within 2 % of $max|F|$ for the rest of the record (`inf`: never, as for the
sinusoid, where every observer keeps a steady amplitude error).

== Trajectory tracking (Tables 2 and 3): every observer with every controller <sec-tracking>
{_matrix_table(td.matrix)}
The paper's experiments give, for TESO+LPD / SESO+NPD, $"IAE"_(x y)$ 1.1194 / 0.2669 and 1.0624 /
0.3110 m s (circle / square): our simulated absolute values are smaller (no friction, noise,
sampling or delay in the model), so the ledger compares ratios and orderings.
{_tracking_claims_text(by_id)}

{figs}

== Theorems 1 and 2 <sec-theorems>
{_bounds_table(td.bounds)}
{_theorem2_steady_text(by_id.get("theorem2-bound"), tol)}

{_prose(THEOREM1_DERIVATION)}

{_prose(THEOREM2_DERIVATION)}
"""


_CAPTIONS = {
    "peaking-posture": "Fig. 6 analogue: step f_x = 10 N, 0.2 m initial posture estimation error.",
    "peaking-velocity": "Fig. 7 analogue: 0.2 m posture and 0.2 m/s velocity estimation errors.",
    "sinusoid": "Fig. 8 analogue: f_x = 2 sin(t) N.",
    "stochastic": "Fig. 9 analogue: d_x = 5 + 2 r(t) N, r standard normal held 0.01 s, seed 0.",
}

Captions = tuple[tuple[str, str, str], ...]


def _time_domain_figures(td: TimeDomainResults) -> tuple[dict[str, Figure], Captions]:
    """The chapter's figures and their (key, width, caption), in order."""
    figs: dict[str, Figure] = {}
    captions: list[tuple[str, str, str]] = []
    for n, runs in td.estimation.items():
        figs[f"est_{n}"] = figures.disturbance_estimates(list(runs.values()))
        captions.append((f"est_{n}", "80%", _CAPTIONS.get(n, n)))
    figs["gains"] = figures.gain_curves(td.gain_ee, td.gain_curves)
    captions.append(("gains", "70%", "Figs. 3-4: NPD gains against e e' (wc = 2.5 rad/s); "
                     "high while the error moves away from zero (e e' > 0)."))  # fmt: skip
    for traj, fig_no in (("circle", "11"), ("square", "12")):
        pair = [td.matrix[(traj, "teso", "lpd")], td.matrix[(traj, "seso", "npd")]]
        name = traj.capitalize()
        figs[f"xy_{traj}"] = figures.xy_path(pair)
        figs[f"err_{traj}"] = figures.tracking_errors(pair)
        figs[f"dist_{traj}"] = figures.disturbance_estimates(pair, channel=0)
        figs[f"u_{traj}"] = figures.control_voltages(pair[1])
        figs[f"k_{traj}"] = figures.controller_gains(pair[1])
        dist = ("x-channel total disturbance and its estimates (TESO starts with a 0.8 m "
                "posture estimation error on the circle)." if traj == "circle"
                else "x-channel disturbance estimates.")  # fmt: skip
        captions += [
            (f"xy_{traj}", "55%", f"{name} (Fig. {fig_no} analogue): path of TESO+LPD and "
             "SESO+NPD against the reference."),
            (f"err_{traj}", "80%", f"{name}: tracking errors."),
            (f"dist_{traj}", "80%", f"{name}: {dist}"),
            (f"u_{traj}", "75%", f"{name}: wheel voltages of SESO+NPD against the motors' 24 V "
             "rating."),
            (f"k_{traj}", "75%", f"{name}: NPD gains over time."),
        ]  # fmt: skip
    return figs, tuple(captions)


def _real_robot_figures(rr: RealRobotResults) -> dict[str, Figure]:
    return {
        "dbode": figures.discrete_bode(list(rr.discrete_responses)),
        "tssweep": figures.ts_sweep(rr.sweep),
        "eqnoise": figures.equal_noise(
            {textwrap.fill(_sensor_label(k, c.sensor), 22): c for k, c in rr.equal_noise.items()}
        ),
        "sweeps": figures.sensitivity_sweeps(rr.sweeps),
    }


def _dc_gain_table(sweep: TsSweep, Ts: float) -> str:
    k = int(np.argmin(np.abs(sweep.Ts - Ts)))
    rows = []
    for design in sweep.designs:
        rows.append([design] + [_num(float(sweep.dc_gain[design][o][k]), 6)
                                for o in sweep.observers])  # fmt: skip
    head = ["design"] + [f"{o.upper()} DC gain of F^/F" for o in sweep.observers]
    return _table(head, rows)


_FILTER_METHODS = {"tustin": "Tustin", "zoh": "zero-order hold"}


def _sensor_label(kind: str, sensor: SensorModel) -> str:
    """A sensor case in a few words, for tables."""
    if sensor.kind == "velocity_sensor":
        text = f"{sensor.sigma_v_m_s:g} m/s velocity sensor"
    elif sensor.velocity_filter_rad_s is None:
        text = "unfiltered difference"
    else:
        text = f"{sensor.velocity_filter_rad_s:g} rad/s filtered difference"
    return text + (" (primary)" if kind == NOISE_PRIMARY else "")


def _sensor_text(kind: str, sensor: SensorModel, Ts: float) -> str:
    """A sensor case in a sentence: where the position and the velocity come from."""
    pos = f"the position from the motion capture ({1e3 * sensor.sigma_q_m:g} mm)"
    if sensor.kind == "velocity_sensor":
        vel = (
            f"the velocity from an assumed separate sensor of {sensor.sigma_v_m_s:g} m/s noise "
            "(the paper's robot has none)"
        )
    elif sensor.velocity_filter_rad_s is None:
        vel = (
            "the velocity from its unfiltered backward difference (q_k - q_(k-1))/Ts (an "
            "arrangement the paper did not use; it bounds what a filter buys)"
        )
    else:
        zeta = sensor.velocity_filter_damping
        shape = "Butterworth" if math.isclose(zeta, 1 / math.sqrt(2)) else f"zeta = {zeta:g}"
        method = _FILTER_METHODS.get(sensor.velocity_filter_method, sensor.velocity_filter_method)
        vel = (
            f"the velocity from a second-order {shape} differentiator of it, "
            f"s wf^2/(s^2 + 2 zeta wf s + wf^2) with wf = {sensor.velocity_filter_rad_s:g} rad/s "
            f"({method}, Ts = {1e3 * Ts:g} ms; the paper names a second-order low-pass filter, "
            "not its cut-off: the realistic robot's is assumed)"
        )
    role = "the paper's arrangement" if kind == NOISE_PRIMARY else "a variant"
    return f"{_sensor_label(kind, sensor)}: {role}, {pos} and {vel}"


def _peak_text(x: float) -> str:
    # Below SAME_N a peak is the integration error of two runs (claims_noise): print it as zero.
    return "0" if x < NOISE_SAME_N else _num(x, 3)


def _equal_noise_table(eq: dict[str, EqualNoiseComparison]) -> str:
    rows = []
    for kind, c in eq.items():
        _, peaks = metric_winners(c)
        for o in OBSERVERS:
            rows.append([
                _sensor_label(kind, c.sensor), o.upper(), _num(c.wo[o], 4),
                _num(c.std_F_hat_N[o], 4), _num(c.bandwidth[o], 4), f"{c.phase_deg[o][-1]:.1f}",
                _num(c.rise_time[o], 3), _peak_text(peaks[o]["posture_peak"]),
                _peak_text(peaks[o]["velocity_peak"]),
            ])  # fmt: skip
    w = next(iter(eq.values())).omega_eval[-1]
    head = ["velocity from", "observer", "wo (rad/s)", "std F^ (N)", "bandwidth (rad/s)",
            f"phase at {w:g} rad/s (deg)", "rise (s)", "posture-error peak (N)",
            "velocity-error peak (N)"]  # fmt: skip
    return "#[\n#set text(size: 8pt)\n#set par(justify: false)\n" + _table(head, rows) + "]\n"


def _names(observers: Iterable[str]) -> str:
    """Observer names in the ledger's order, upper case."""
    chosen = set(observers)
    return ", ".join(o.upper() for o in OBSERVERS if o in chosen)


def _equal_noise_verdict(eq: dict[str, EqualNoiseComparison], claim: Claim | None) -> str:
    """The ledger's verdict on equal noise, then a table of who wins each group of metrics."""
    rows = []
    for kind, c in eq.items():
        best, _ = metric_winners(c)
        groups = metric_groups(c)
        won = sum(v == "seso" for v in best.values())
        rows.append([_sensor_label(kind, c.sensor), f"{won} of {len(best)}",
                     *(_names(best[k] for k in keys) for keys in groups.values())])  # fmt: skip
    head = ["velocity from", "SESO wins", *(f"{g}: won by" for g in groups)]
    verdict = "" if claim is None else f"Ledger, `equal-noise-advantage`: {_verdict_why(claim)}\n"
    return verdict + "#[\n#set text(size: 8pt)\n" + _table(head, rows) + "]\n"


def _refused_text(sw: Sweep) -> list[str]:
    """One sentence per pair whose runs along a sweep were refused as unstable or diverged."""
    out = []
    for p, (o, c) in enumerate(sw.pairs):
        for mask, what in (
            (sw.unstable, "refused: the linearized sampled loop is unstable"),
            (sw.diverged, "diverged"),
        ):
            vals = sw.values[np.asarray(mask)[p]]
            if vals.size:
                at = ", ".join(f"{v:g}" for v in vals)
                out.append(
                    f"{o.upper()}+{c.upper()} at {sw.parameter} = {at} {sw.unit} is {what} "
                    "(marked x, no ratio)."
                )
    return out


def _sweeps_caption(sweeps: Mapping[str, Sweep]) -> str:
    """The sweeps figure's caption: what is plotted, the least ratio, the refused points."""
    first = next(iter(sweeps.values()))
    (o0, c0), (o1, c1) = first.pairs[:2]
    base, prop = f"{o0.upper()}+{c0.upper()}", f"{o1.upper()}+{c1.upper()}"
    worst = (math.inf, "", "", 0.0, "")
    below, refused = 0, []
    for sw in sweeps.values():
        adv = sw.advantage
        below += int(np.sum(adv[np.isfinite(adv)] <= 1.0))
        refused += _refused_text(sw)
        if not np.isfinite(adv).any():
            continue
        k, i = np.unravel_index(np.nanargmin(adv), adv.shape)
        if adv[k, i] < worst[0]:
            worst = (float(adv[k, i]), sw.index_names[i], sw.parameter, sw.values[k], sw.unit)
    text = (
        f"How the {base} / {prop} ratio of each index moves along each sweep of the realistic "
        f"robot ({first.scenario}; > 1: {prop} tracks better). "
        + (
            f"{prop} tracks better on every index at every point that ran"
            if below == 0
            else f"{prop} tracks no better at {below} (point, index) pairs"
        )
        + f"; the least ratio is {worst[0]:.2f} ({worst[1]} at {worst[2]} = {worst[3]:g} "
        f"{worst[4]})."
    )
    return " ".join([text, *refused])


def _realistic_claim_text(claim: Claim | None) -> str:
    """Tables 2-3 on the realistic robot (ledger): verdict, why, ratios beside the paper's."""
    if claim is None:
        return ""
    m = claim.measured
    rows = [
        [traj, _index_name(idx), _num(m[f"paper_ratio_{traj}_{idx}"], 3),
         _num(m[f"ratio_{traj}_{idx}"], 3), _num(m[f"ratio_{traj}_{idx}_estimated"], 3)]
        for traj in ("circle", "square") for idx in INDICES
        if f"paper_ratio_{traj}_{idx}" in m
    ]  # fmt: skip
    closer = "TESO's estimates" if m.get("closer_is_estimated") else "the measurements"
    return f"""
Tables 2-3 re-evaluated on this robot over {m.get("n_seeds", 0):g} noise seeds (ledger,
`tables-realistic-robot`): {_verdict_why(claim)}
TESO+LPD / SESO+NPD from the indices of the measured posture (as the experiment's, from
OptiTrack), geometric means over the seeds, with the PD of TESO+LPD on the measured states and on
TESO's estimated ones (a common implementation):
#[#set text(size: 8pt)
{_table(["trajectory", "index", "paper (experiment)", "ours, PD on measurements",
         "ours, PD on TESO's estimates"], rows)}]
{_tx(f"Closer to the experiment: the PD on {closer} (log-ratio distance "
    f"{m.get('log_distance_estimated', math.nan):.3f} on the estimates against "
    f"{m.get('log_distance_measured', math.nan):.3f} on the measurements).")}
"""  # fmt: skip


def _sampled_summary(rr: RealRobotResults) -> str:
    """How the realistic robot compares with the ideal sampled one and with the experiment."""
    better = closer = below = total = 0
    iae = {}
    k = INDICES.index("iae_xy")
    for traj, paper in (("circle", PAPER_TABLE2), ("square", PAPER_TABLE3)):
        ind = {
            (label, pair): rr.runs[(traj, label, pair)].tracking_indices()
            for (t, label, pair) in rr.runs
            if t == traj
        }
        base, prop = ind[("realistic", "teso+lpd")], ind[("realistic", "seso+npd")]
        better += sum(prop[i] < base[i] for i in INDICES)
        iae[traj] = (base["iae_xy"] / prop["iae_xy"], paper["teso_lpd"][k] / paper["seso_npd"][k])
        for pair, key in (("teso+lpd", "teso_lpd"), ("seso+npd", "seso_npd")):
            for i, name in enumerate(INDICES):
                p, ideal = paper[key][i], ind[("ideal, sampled", pair)][name]
                real = ind[("realistic", pair)][name]
                closer += abs(math.log(real / p)) < abs(math.log(ideal / p))
                below += real < p
                total += 1
    n = 2 * len(INDICES)
    return _tx(
        "The table's indices are those of the true posture (noise seed 0). The realistic robot "
        f"moves {closer} of our {total} absolute values towards the experiment's, and {below} of "
        f"them stay below it. SESO+NPD is below TESO+LPD on {better} of the {n} indices; its "
        f"IAE_xy advantage is {iae['circle'][0]:.2f} x on the circle and {iae['square'][0]:.2f} x "
        f"on the square (the experiment's: {iae['circle'][1]:.2f} and {iae['square'][1]:.2f})."
    )


def _sampled_section(
    fig_paths: dict[str, str], rr: RealRobotResults, by_id: Mapping[str, Claim]
) -> str:
    rows = []
    for (traj, label, pair), r in rr.runs.items():
        m = r.tracking_indices()
        rows.append(
            [traj, label, pair.upper()]
            + [_num(m[k], 4) for k in INDICES]
            + [_num(m["peak_voltage"], 3), f"{100 * max(r.saturation_fraction):.1f} %"]
        )
    paper = []
    for traj, table in (("circle", PAPER_TABLE2), ("square", PAPER_TABLE3)):
        for key, vals in table.items():
            paper.append([traj, "paper's experiment", key.replace("_", "+").upper()]
                         + [_num(v, 4) for v in vals] + ["-", "-"])  # fmt: skip
    table = _table(["trajectory", "robot", "pair", *(_index_head(k) for k in INDICES),
                    "peak |u| (V)", "saturated"],
                   rows + paper)  # fmt: skip
    b = REALISTIC
    s, fr, mm = b.sensors, b.friction, b.mismatch
    return f"""
== The sampled-data loop: the robot as built <sec-sampled>
The continuous robot runs with the controller and a discrete observer (current form) at
$T_s$ = {1e3 * b.Ts:g} ms, a zero-order hold on the wheel voltages, and in the *realistic* case
OptiTrack position noise ({s.sigma_xy_mm:g} mm, {s.sigma_theta_mrad:g} mrad), velocity from a
second-order filtered difference ({s.cutoff_rad_s:g} rad/s), $plus.minus$ {b.u_limit_v:g} V
saturation, Coulomb and viscous wheel friction ({fr.coulomb_n[0]:g} N, {fr.viscous_n_s_m[0]:g} N s/m
per wheel, tanh-regularized) and a plant {100 * mm.rel_m:g} % heavier, with
{100 * mm.rel_Iv:g} % more inertia and damping than the model the observer and
controller use. These values are assumptions: the paper states none of them.
#[#set text(size: 7.5pt)
{table}]
{_sampled_summary(rr)}
{_realistic_claim_text(by_id.get("tables-realistic-robot"))}
#figure(image("{fig_paths["sweeps"]}", width: 100%),
  caption: [{_tx(_sweeps_caption(rr.sweeps))}]) <fig-sweeps>
"""


def _real_robot_section(
    fig_paths: dict[str, str], rr: RealRobotResults, by_id: Mapping[str, Claim]
) -> str:
    eq = rr.equal_noise
    ref = eq[NOISE_PRIMARY] if NOISE_PRIMARY in eq else next(iter(eq.values()))
    cases = "\n".join(f"+ {_tx(_sensor_text(k, c.sensor, c.Ts))}." for k, c in eq.items())
    return f"""
= On a real robot: sampling and measurement noise
The paper ran its control law in MATLAB over WiFi at an unstated rate, measured position with
OptiTrack (2 mm) and filtered a velocity from it. This chapter asks what sampling and noise do to
the observers' comparison; every number is computed from the discrete observers of
`omr_freq.discrete` and the noise model of `omr_freq.noise`.

== Discrete-time observers
Each observer is discretized from its measured-signal realization (exact zero-order hold, forward
Euler, Tustin) or designed directly in discrete time with all error poles at $z = e^(-omega_o T_s)$,
in *current* form (the estimate at step $k$ uses $y_k$) and *predictive* form (uses $y_(k-1)$). The
disturbance path is evaluated with the force held and the plant sampled exactly.
#figure(image("{fig_paths["dbode"]}", width: 80%),
  caption: [SESO at $T_s$ = {1e3 * rr.Ts_s:g} ms: discrete $F -> hat(F)$ beside the continuous
  one.]) <fig-dbode>
#figure(image("{fig_paths["tssweep"]}", width: 100%),
  caption: [How far each discretization moves the phase (at {rr.sweep.wo:g} rad/s) and the
  bandwidth as $T_s$ grows ($omega_o$ = {rr.sweep.wo:g} rad/s).]) <fig-tssweep>
DC gain of $hat(F)/F$ at $T_s$ = {1e3 * rr.Ts_s:g} ms (1 = unbiased; `inf`: a plant integrator is
not cancelled, so the estimate of a constant force drifts, as for TESO discretized by zero-order
hold, which treats the position as held between samples):
{_dc_gain_table(rr.sweep, rr.Ts_s)}

== The noise trade-off at equal noise <sec-equal-noise>
The paper names noise tolerance as SESO's only drawback without a number; the frequency chapter
measures it at equal $omega_o$ (ledger: `seso-noise-drawback`). Here every observer is tuned to
pass the same noise std into $hat(F)$ as {ref.reference.upper()} at $omega_o$ =
{ref.wo_ref:g} rad/s, in the experiment's LPD loop ($K_p$ = {ref.Kp:g}, $K_d$ = {ref.Kd:g}) at
$T_s$ = {1e3 * ref.Ts:g} ms, for {len(eq)} sensor cases, the primary one first:
{cases}

Then phase lag, response speed and the peaking caused by the initial estimation errors of
Figs. 6-7 are compared at each observer's matched $omega_o$ (ledger: `equal-noise-advantage`; a
peak below {NOISE_SAME_N:g} N, the integration error, is 0).
{_equal_noise_table(eq)}
#figure(image("{fig_paths["eqnoise"]}", width: 80%),
  caption: [Bandwidth and phase lag at equal noise, per sensor case (velocity from): the observer
  with the least noise per unit of bandwidth can afford the highest $omega_o$.]) <fig-eqnoise>
{_equal_noise_verdict(eq, by_id.get("equal-noise-advantage"))}
SESO's direct feed-through of the velocity innovation passes the velocity's noise without roll-off,
so at its noise TESO and RESO can afford a higher $omega_o$, which buys them bandwidth and phase. It
does not buy them SESO's freedom from peaking: neither initial error enters SESO's disturbance error
(Eq. 12), so its peaks are zero at any $omega_o$, as RESO's posture-error peak is (up to the
integration error), while TESO's peaks grow as $omega_o^2$ and RESO's velocity-error peak as
$omega_o$.
{_sampled_section(fig_paths, rr, by_id)}
"""


def _robustness_section(
    fig_paths: dict[str, str],
    results: dict[str, CampaignResult],
    accuracy: dict[str, float] | None = None,
) -> str:
    first = next(iter(results.values())).campaign
    settings = f"{first.method} at rtol {first.rtol:g}, atol {first.atol:g}"
    if accuracy:
        checked = "; ".join(
            f"{name} {err:.1e}" if math.isfinite(err) else f"{name}: no run completed"
            for name, err in accuracy.items()
        )
        draws = min(_ACCURACY_RUNS, *(r.runs for r in results.values()))
        settings += (
            f"; the largest |q| error (x, y in m, theta in rad) of the draws re-run against a "
            f"DOP853 reference at rtol 1e-10 (the first {draws} draws of every pair): {checked}"
        )
    parts = []
    for name, r in results.items():
        s = summary_dict(r)
        rows = []
        for pair, stats in s["pairs"].items():
            rows.append([pair.upper()] + [
                f"{_num(v['median'], 4)} [{_num(v['q05'], 3)}, {_num(v['q95'], 3)}]"
                for v in stats.values()
            ])  # fmt: skip
        head = ["pair"] + [
            f"{_index_head(k)}: median [5 %, 95 %]" for k in next(iter(s["pairs"].values()))
        ]
        wins = []
        for better, than, what in (
            (("seso", "npd"), ("teso", "lpd"), "SESO+NPD better than TESO+LPD"),
            (("seso", "lpd"), ("teso", "lpd"), "SESO+LPD better than TESO+LPD (observer alone)"),
            (("seso", "npd"), ("seso", "lpd"), "SESO+NPD better than SESO+LPD (controller alone)"),
        ):
            fr = [f"{100 * win_fraction(r, k, better, than):.1f} %" for k in INDICES]
            wins.append([what, *fr])
        parts.append(f"""
== {name.capitalize()}: {r.runs} draws, {s["failed_runs"]} failed
#[#set text(size: 8pt)
{_table(head, rows)}]
Share of draws (same plant, same start) on which one pair beats another:
#[#set text(size: 8pt)
{_table(["comparison", *(_index_name(k) for k in INDICES)], wins)}]
#figure(image("{fig_paths[f"mc_{name}"]}", width: 95%),
  caption: [{_tx(f"{name.capitalize()}: tracking indices over {r.runs} randomized plants.")}])
""")
    return f"""
= Robustness: every pair under parameter uncertainty
Each draw perturbs the plant's mass, inertia and damping ($m$, $I_v$, $p_1$, uniformly within
20 %) and its start (5 cm, 0.05 rad), while the observer and the controller keep the nominal model;
every observer $times$ controller pair runs on the same draws (seeded, identical whatever the
executor). The compiled loop (`omr_freq.sim`) integrates every run with {_tx(settings)}.
`omr-freq montecarlo` runs the same campaigns; `make bench` checks the error of every run of its
1000-run campaign.
{"".join(parts)}
"""


def _loop_figures(ch: LoopChapter) -> dict[str, Figure]:
    from omr_freq.figures_loop import delay_limits_figure, sensitivity_figure, tradeoff_figure
    from omr_freq.studies.ren2020.claims_loop import REPORT_CONSTRAINTS

    return {
        "loop_st": sensitivity_figure(ch.continuous),
        "loop_delays": delay_limits_figure(ch.limits),
        "loop_tradeoff": tradeoff_figure(
            [r.tradeoff for r in ch.tuning],
            ch.tuning,  # type: ignore[misc]
            REPORT_CONSTRAINTS,
        ),
    }


def _margins_rows(ms: Sequence[LoopMargins]) -> list[list[str]]:
    rows = []
    for m in ms:
        if not m.stable:
            rows.append([m.observer.upper(), m.channel, "unstable"] + ["-"] * 6)
            continue
        gm = ", ".join(f"{g:.3g}" for g in m.gain_margins_db) or "inf"
        dm = f"{1e3 * m.delay_margin_s:.0f}"  # type: ignore[operator]
        if m.Ts is not None:
            dm += f" ({m.delay_margin_samples:.1f})"
        rows.append(
            [
                m.observer.upper(),
                m.channel,
                _num(m.crossover_rad_s, 4),  # type: ignore[arg-type]
                _num(m.phase_margin_deg, 3),
                gm,
                dm,
                _num(m.disk_margin, 3),  # type: ignore[arg-type]
                _num(m.sensitivity_peak, 4),
                _num(m.complementary_sensitivity_peak, 4),
            ]
        )  # type: ignore[arg-type]
    return rows


_MARGIN_HEAD = ("observer", "ch", "w_c (rad/s)", "PM (deg)", "GM (dB)", "DM (ms)", "disk",
                "max|S|", "max|T|")  # fmt: skip


def _loop_margins_part(fig_paths: dict[str, str], ch: LoopChapter) -> str:

    xs = [m for m in ch.continuous if m.channel == "x" and m.stable]
    fastest = max(xs, key=lambda m: m.crossover_rad_s or 0.0)
    least_dm = min(xs, key=lambda m: m.delay_margin_s or math.inf)
    most_pm = max(xs, key=lambda m: m.phase_margin_deg or 0.0)
    st_text = (
        f"In x, {fastest.observer.upper()}'s loop crosses over highest "
        f"({fastest.crossover_rad_s:.3g} rad/s), {least_dm.observer.upper()}'s has the least delay "
        f"margin ({1e3 * (least_dm.delay_margin_s or 0.0):.0f} ms) and "
        f"{most_pm.observer.upper()}'s the largest phase margin ({most_pm.phase_margin_deg:.3g} "
        "deg)."
    )
    return f"""
= From analysis to the robot: the loop <sec-loop>
The observer's Bode plot does not decide whether a robot runs; the loop does. Per channel the loop
is broken at the plant input (the generalized force), the nominal robot linearized at rest
($M_j q'' + C_(j j) q' = tau$, the damping of Eq. (1)), the PD on the measured states
($k_p$ = {ch.kp:g}, $k_d$ = {ch.kd:g}: the tracking scenarios' gains), the observer fed the
commanded force; $omega_o$ = {ch.wo:g} rad/s. `omr-freq margins` prints these numbers (`--ts`
for the sampled loop).
DM: delay margin $min_i "PM"_i / omega_(c,i)$ (in samples for the sampled loop); GM: the gain
margin at each phase crossover ($infinity$: none); disk: the balanced disk margin.

Continuous loop:
#[#set text(size: 8pt)
{_table(_MARGIN_HEAD, _margins_rows(ch.continuous))}]
Sampled loop, $T_s$ = {1e3 * ch.Ts:g} ms (ZOH plant, current-form discrete observer, no
transport delay; the zero-order hold alone costs about $T_s/2$ of delay margin):
#[#set text(size: 8pt)
{_table(_MARGIN_HEAD, _margins_rows(ch.sampled))}]
#figure(image("{fig_paths["loop_st"]}", width: 92%),
  caption: [Sensitivity $S = 1/(1 + L)$ and complementary sensitivity $T = L/(1 + L)$ of the
  continuous loop; dots mark the peaks. {_tx(st_text)}]) <fig-loop-st>
"""


def _loop_delay_part(fig_paths: dict[str, str], ch: LoopChapter, claims: Sequence[Claim]) -> str:
    from omr_freq.studies.ren2020.claims_loop import LOST_RULE

    rows = [
        [lim.observer.upper(), lim.case, f"{1e3 * lim.predicted_margin_s:.0f}",
         str(lim.predicted_samples), str(lim.rotating_samples),
         "-" if lim.linear_samples is None else str(lim.linear_samples),
         "none" if lim.simulated_samples is None else str(lim.simulated_samples)]
        for lim in ch.limits
    ]  # fmt: skip
    claim = next((x for x in claims if x.id == "delay-margin-prediction"), None)
    verdict = ""
    if claim is not None:
        verdict = (f"Ledger: `delay-margin-prediction` {_verdict_mark(claim.verdict)}. "
                   f"{_tx(claim.explanation)}")  # fmt: skip
    head = ["observer", "case", "DM (ms)", "predicted", "turning", "linear", "simulated"]
    return f"""
== The delay limit, predicted and simulated <sec-loop-delay>
The realistic-robot delay sweep (@sec-sampled) ends where the linearized loop of SESO + NPD is
refused as unstable; this section predicts that limit from the margins. The simulated loop
(`omr_freq.sim`, the nonlinear robot sampled at {1e3 * ch.Ts:g} ms, the LPD
above) is run with $d$ samples of delay, and the first lost $d$ is found by bisection;
{_tx(LOST_RULE)}. The prediction is the first whole delay beyond the sampled loop's delay margin,
over the channels (with the velocity differentiator for the realistic robot); "turning" adds the
rotation of the delayed force, $tau = "PM" / (omega_c + |dot(theta)_d|)$; "linear" is the first
unstable $d$ of the linearized sampled loop itself (`sampled_loop_stability`), which the margin
must reproduce.
#[#set text(size: 8pt)
{_table(head, rows)}]
#figure(image("{fig_paths["loop_delays"]}", width: 85%),
  caption: [First lost delay: simulated (bars) against the margin's prediction (lines) and the
  prediction with the turning body (triangles).]) <fig-loop-delays>
{verdict}
"""


def _loop_tuning_part(fig_paths: dict[str, str], ch: LoopChapter) -> str:
    from omr_freq.analysis.margins import KD_TRACKING, KP_TRACKING
    from omr_freq.analysis.tuning import BINDING_LABELS, VELOCITY_CUTOFF, WO_REFERENCE
    from omr_freq.studies.ren2020.claims_loop import REPORT_CONSTRAINTS, REPORT_NOISE_MM

    rows = []
    for r in ch.tuning:
        tr, d = r.tracking, r.to_dict()
        rows.append([r.observer.upper(), _num(r.wo, 3), _num(r.kp, 3), _num(r.kd, 3),
                     BINDING_LABELS[r.binding], _num(1e3 * float(d["delay_margin_s"]), 3),  # type: ignore[arg-type]
                     _num(float(d["phase_margin_deg"]), 3), _num(r.noise_std_N, 3),  # type: ignore[arg-type]
                     _num(tr["iae_xy"], 3), _num(1e3 * tr["mae_xy"], 3),
                     _num(tr["peak_estimation_error_N"], 3)])  # fmt: skip
    by_binding: dict[str, list[str]] = {}
    for r in ch.tuning:
        by_binding.setdefault(BINDING_LABELS[r.binding], []).append(r.observer.upper())
    top = max(ch.tuning, key=lambda r: r.wo)
    tune_text = (
        "; ".join(f"{' and '.join(v)}: {k} binds" for k, v in by_binding.items())
        + f". The highest wo that meets all three is {top.observer.upper()}'s, {top.wo:.3g} rad/s."
    )
    c = REPORT_CONSTRAINTS
    head = ["observer", "wo (rad/s)", "kp (1/s²)", "kd (1/s)", "binding", "DM (ms)", "PM (deg)",
            "std F^ (N)", "IAE_xy (m s)", "MAE_xy (mm)", "peaking (N)"]  # fmt: skip
    w5 = f"{WO_REFERENCE:g}"
    return f"""
== Choosing $omega_o$ <sec-choosing-wo>
`omr-freq tune` sweeps $omega_o$ for one observer on the robot as built
($T_s$ = {1e3 * ch.Ts:g} ms, velocity from the {VELOCITY_CUTOFF:g} rad/s differentiator,
position noise {REPORT_NOISE_MM:g} mm) with the PD scaled with it,
$k_p = {KP_TRACKING:g} (omega_o/{w5})^2$, $k_d = {KD_TRACKING:g} (omega_o/{w5})$ (the paper's
design is the point $omega_o$ = {w5}), and picks the largest $omega_o$ that meets the
constraints, here delay margin $>=$ {c.min_delay_margin_s:g} s, phase margin
$>=$ {c.min_phase_margin_deg:g} deg and a standard deviation of $hat(F)$ from the noise
$<=$ {c.max_noise_std_N:g} N. At the choice, the circle runs on the realistic robot with that noise
($"IAE"_(x y)$ in m s, $"MAE"_(x y)$ in mm, peaking: the largest $|hat(F)_x - F_x|$ in N over
the first
$10/omega_o$).
#[#set text(size: 8pt)
{_table(head, rows)}]
#figure(image("{fig_paths["loop_tradeoff"]}", width: 80%),
  caption: [The trade-off behind the choice: margins fall and noise grows with $omega_o$; dotted
  lines are the constraints, vertical lines the chosen $omega_o$.]) <fig-choosing-wo>
{_tx(tune_text)} SESO's direct velocity feed-through passes the most noise per unit of bandwidth,
which is what a noise limit charges it for.
"""


def _pid_table(rows: list[list[str]]) -> str:
    """The equivalent PID's gains, each column in its unit."""
    return _table(["observer", "Ki (N/(m·s))", "Kp (N/m)", "Kd (N s/m)", "F_o (s)"], rows, raw=True)


def _loop_pid_part(ch: LoopChapter) -> str:
    from omr_freq.analysis.pid import equivalent_pid

    rows = []
    for o, n in ch.pid.items():
        f_o = to_typst(equivalent_pid(o).observer_filter)
        rows.append([o.upper(), _num(n["Ki"], 5), _num(n["Kp"], 5), _num(n["Kd"], 5),
                     f"$ {f_o} $"])  # fmt: skip
    seso = equivalent_pid("seso")
    return f"""
== The equivalent PID <sec-pid>
With constant gains the observer and the PD are one linear controller of the measured posture.
Eliminating $hat(F)$ and $tau$ symbolically gives $tau = M dot.double(q)_d - C(s) e$: an
acceleration feedforward and the feedback $C(s)$, which the derivation writes as a PID of the
low-frequency expansion behind a filter, $C = (K_i/s + K_p + K_d s) F(s)$, and also as the
measured PD plus the observer's PID behind a unit-DC low-pass $F_o$ of order $n - 1$:
$C(s) = M (k_p + k_d s) + M g (k_p/s + k_d + s) F_o (s)$ with $g = omega_o/n$. For SESO
$F_o = 1$:
$ C_"SESO" (s) = {to_typst(seso.feedback)}, quad K_i = {to_typst(seso.Ki)},
  K_p = {to_typst(seso.Kp)}, K_d = {to_typst(seso.Kd)}, $
an ideal PID (with the velocity measured, its derivative term needs no filter). `omr-freq tf seso
--pid` prints the forms; at $omega_o$ = {ch.wo:g}, $k_p$ = {ch.kp:g}, $k_d$ = {ch.kd:g} and $M_x$:
#[#set text(size: 8pt)
{_pid_table(rows)}]
`omr-freq export-c` writes the chosen discrete observer as a self-contained C99 header (the tests
compile it and hold it to the Python observer to 1e-9 N, and TESO's current form to pyadrc's).
"""


def _loop_section(fig_paths: dict[str, str], ch: LoopChapter, claims: Sequence[Claim]) -> str:
    """The chapter "From analysis to the robot": margins, delay limits, choosing wo, the PID."""
    return (
        _loop_margins_part(fig_paths, ch)
        + _loop_delay_part(fig_paths, ch, claims)
        + _loop_tuning_part(fig_paths, ch)
        + _loop_pid_part(ch)
    )


# Typst markup (math between $): the chapter's opening, with the rivals' definitions.
_RIVALS_TEXT = """Beside the paper's three, four observers that other work offers for the same
two problems (the initial peaking and the phase lag), each written once and run on every
backend: *GESO*, the generalized ESO with a second extended state ($F$ and $dot(F)$ estimated,
all four poles at $-omega_o$); *TV-GESO*, TESO whose bandwidth rises as
$omega_o (t) = min(0.1 thin omega_o e^(5 t), omega_o)$ (the exponential schedule of Zhao and
Guo, 2015, for the time-varying gains of the paper's refs. [13-16]); *fal-ESO*, Han's nonlinear
ESO with $"fal"(e, alpha, delta)$ in its second and third corrections ($alpha = 0.5, 0.25$,
$delta = 0.01$ m; Han, 2009; ref. [17]); and the *cascade ESO* of Łakomy and Madoński (2021), a
TESO at $omega_o$ driven by the measurement and a second at $2 omega_o$ driven by the first's
position estimate. Every number below is measured by simulation the same way for every observer
(the tests hold the linear ones against their transfer functions): the noise of $hat(F)$ at rest
with the realistic sensors (2 mm posture noise, 10 ms sampling, every observer discretized by
the zero-order hold of its realization), the largest $|hat(F) - F|$ with Fig. 7's initial
errors, and the phase lag at 1 rad/s from Fig. 8's sine."""


def _iae(x: float) -> str:
    return "unstable" if math.isnan(x) else _num(x, 3)


def _scorecard_table(rv: RivalsResults) -> str:
    rows = []
    for name, card in rv.scorecards.items():
        rows.append([figures.LABELS[name], *(_num(card[k], 3) for k in (
            "peak_fig6_n", "peak_fig7_n", "steady_fig8_n", "rms_fig9_n", "noise_std_n")),
            *(_iae(card[f"iae_xy_{t}_{c}_{r}"]) for t, c, r in TRACKING_CASES)])  # fmt: skip
    heads = [f"IAE_xy {t} {c.upper()}{' realistic' if r == 'realistic' else ''} (m s)"
             for t, c, r in TRACKING_CASES]  # fmt: skip
    return _table(
        ["observer", "peak Fig. 6 (N)", "peak Fig. 7 (N)", "steady Fig. 8 (N)", "RMS Fig. 9 (N)",
         "noise (N)", *heads],
        rows,
    )  # fmt: skip


def _equal_noise_rival_table(rv: RivalsResults) -> str:
    cases = TRACKING_CASES
    rows = []
    for name, p in rv.equal.items():
        if p is None:
            rows.append([figures.LABELS[name], "not reached", *[""] * (3 + len(cases))])
            continue
        pt = p.point
        rows.append([figures.LABELS[name], _num(pt.wo, 3), _num(pt.noise_std_n, 3),
                     _num(pt.peak_n, 3), f"{pt.lag_deg:.1f}",
                     *(_iae(p.tracking[f"{t}/{c}/{r}"]) for t, c, r in cases)])  # fmt: skip
    heads = [f"IAE_xy {t} {c.upper()}{' realistic' if r == 'realistic' else ''} (m s)"
             for t, c, r in cases]  # fmt: skip
    return _table(["observer", "wo (rad/s)", "noise (N)", "peak (N)", "lag (deg)", *heads], rows)


def _arm_scenarios_text() -> str:
    rows = [[n, arm_scenario(n).title, f"{arm_scenario(n).duration:g}",
             f"{arm_scenario(n).wo:g}", f"{arm_scenario(n).wc:g}"]
            for n in ARM_SCENARIO_NAMES]  # fmt: skip
    m1, m2 = nominal_inertia(arm_scenario("arm-step").arm)
    text = (
        "The arm (two 1 kg, 1 m uniform rods in a vertical plane) is controlled as ADRC practice "
        f"does: per joint M_j q_j'' + F_j = tau_j with the nominal diagonal inertia (M_1 = "
        f"{m1:.4g}, M_2 = {m2:.4g} kg m^2, the mean over the elbow angle), everything else (the "
        "coupling of the joints, Coriolis and centrifugal torques, gravity, friction, the "
        "inertia mismatch) in F_j, estimated by one ESO per joint; the paper's LPD (kp = wc^2, "
        "kd = 2 wc) and NPD laws. The equations come from the Lagrangian "
        "(omr_freq.symbolic.arm) and are compiled from it."
    )
    return (
        _tx(text) + "\n\n" + _table(["scenario", "what", "T (s)", "wo (rad/s)", "wc (rad/s)"], rows)
    )


def _arm_section(res: ArmResults) -> str:
    """The chapter "A second kind of robot": scenarios, the joints' loops, tracking, ledger."""
    freq_rows = [
        [f.observer.upper(), f.joint, _num(f.margins.phase_margin_deg, 4),
         _num(f.margins.crossover_rad_s, 4), _num(f.margins.delay_margin_s, 4),
         f"{f.omega_ref:g}", _num(f.gain, 4), _num(f.lag_deg, 4)]
        for f in res.frequency
    ]  # fmt: skip
    track_rows = [
        [sc, f"{o.upper()}+{c.upper()}", *(_num(m[f"{k}_{j}"], 4)
                                           for k in ("iae", "mae", "peak_tau")
                                           for j in ARM_CHANNELS)]
        for (sc, o, c), m in res.tracking.items()
    ]  # fmt: skip
    freq_intro = _tx(
        "Per joint, the nominal loop is the paper's channel loop with M_j and the joint's "
        "friction: with b_j = 0 its margins do not depend on M_j, so both joints have the same "
        "margins; what differs between them is F. The F -> F^ filter (independent of M_j) at "
        "each joint's reference frequency:"
    )
    freq_head = ["observer", "joint", "PM (deg)", "w_c (rad/s)", "delay margin (s)",
                 "w_ref (rad/s)", "|F^/F|", "lag (deg)"]  # fmt: skip
    track_head = ["scenario", "pair", "IAE q1 (rad s)", "IAE q2 (rad s)", "MAE q1 (rad)",
                  "MAE q2 (rad)", "peak tau1 (N m)", "peak tau2 (N m)"]  # fmt: skip
    return f"""
= A second kind of robot: the two-link arm <chap-arm>
{_arm_scenarios_text()}

== The frequency analysis per joint
{freq_intro}
{_table(freq_head, freq_rows)}

== Tracking
{_table(track_head, track_rows)}

== The arm's ledger
{_ledger(res.claims, level=3)}
"""


def _rivals_figures(rv: RivalsResults) -> dict[str, Figure]:
    return {
        "rivals_bode": figures.bode_comparison(rv.frequency),
        "rivals_peaking": figures_rivals.peaking_errors(rv.peaking),
        "rivals_tradeoff": figures_rivals.tradeoff_curves(rv.trade, rv.equal, rv.target_n),
    }


def _rivals_chapter(design: RobotDesign, directory: Path) -> tuple[RivalsResults, dict[str, str]]:
    """The rivals' results and their figures written to ``directory`` (file names by key): one
    task, run by a pool worker alongside the rest of the report."""
    rv = rivals(design=design)
    saved = {key: figures.save(fig, directory / f"{key}.svg").name
             for key, fig in _rivals_figures(rv).items()}  # fmt: skip
    return rv, saved


def _rivals_section(fig_paths: dict[str, str], rv: RivalsResults | None) -> str:
    """The chapter "The paper's rivals": frequency domain, peaking, the trade-off, the claims."""
    if rv is None:
        return ""
    best = {k: min((n for n, p in rv.equal.items() if p is not None),
                   key=lambda n, k=k: getattr(rv.equal[n].point, k))
            for k in ("peak_n", "lag_deg")}  # fmt: skip
    tracked = {n: p.tracking["circle/npd/realistic"] for n, p in rv.equal.items()
               if p is not None and not math.isnan(p.tracking["circle/npd/realistic"])}  # fmt: skip
    track = min(tracked, key=tracked.get)
    L = figures.LABELS
    return f"""
= The paper's rivals <sec-rivals>
{_RIVALS_TEXT}

== Frequency domain of the linear ones
{_frequency_table(rv.frequency)}
#figure(image("{fig_paths["rivals_bode"]}", width: 80%),
  caption: [$F -> hat(F)$ of the linear observers at $omega_o = 5$ rad/s. GESO and the cascade
  lag least and overshoot in magnitude (their numerators have zeros).]) <fig-rivals-bode>

== The paper's tests, for every observer at the same bandwidth
At $omega_o = 5$ rad/s: the peak of $|hat(F) - F|$ with Fig. 6's posture error and with Fig.
7's posture and velocity errors, the steady amplitude of $hat(F) - F$ against Fig. 8's sine, its
RMS against Fig. 9's stochastic disturbance (from $t = 10 slash omega_o$), the noise of $hat(F)$
at rest with the realistic sensors, and $"IAE"_(x y)$ of the circle and the square on the ideal
robot and of the circle on the realistic one ("unstable": its 10 ms loop is, and is not run).
{_scorecard_table(rv)}
#figure(image("{fig_paths["rivals_peaking"]}", width: 80%),
  caption: [$|hat(F) - F|$ with Fig. 7's initial errors at $omega_o = 5$ rad/s (log scale).
  ]) <fig-rivals-peaking>

== The trade-off: noise against peaking and lag
Each observer is swept over $omega_o$ from 0.1 to 20 rad/s; at each point the $hat(F)$ noise, the
peak and the lag are measured. The ringed points share one noise level: TESO's at the paper's
$omega_o = 5$ rad/s, {_num(rv.target_n, 3)} N; each observer's bandwidth there is found by root
finding on its measured noise. At that noise {L[best["peak_n"]]} peaks least,
{L[best["lag_deg"]]} lags least, and {L[track]} tracks the circle best on the realistic robot.
#figure(image("{fig_paths["rivals_tradeoff"]}", width: 100%),
  caption: [The designer's figure: for each family, $hat(F)$ noise at rest with the realistic
  sensors against the peak with Fig. 7's errors (left) and the lag at 1 rad/s (right), $omega_o$
  swept; rings at equal noise. A loop that is unstable at 10 ms (RESO and SESO at the largest
  $omega_o$ with the LPD of Sec. 4.2) is left out, not plotted.]) <fig-rivals-tradeoff>
{_equal_noise_rival_table(rv)}

== Claims of the rivals' literature
{_ledger(rv.claims, level=3)}
"""


def typst_source(
    fig_paths: dict[str, str],
    claims: Sequence[Claim],
    cmp: FrequencyComparison,
    params: RobotParams,
    td: TimeDomainResults | None = None,
    rr: RealRobotResults | None = None,
    mc: dict[str, CampaignResult] | None = None,
    td_captions: Captions = (),
    mc_accuracy: dict[str, float] | None = None,
    loop: LoopChapter | None = None,
    design: RobotDesign = PAPER_DESIGN,
    rivals: RivalsResults | None = None,
    arm: ArmResults | None = None,
) -> str:
    """The typst document for already computed results and figure files (relative paths).
    ``rivals``: the chapter comparing the rival observers, ``arm``: the two-link arm's (each
    left out without it).

    Without ``td`` (``rr``, ``loop``) the time-domain chapter (the sampling and noise chapter, the
    loop chapter) is left out; ``mc_accuracy`` (max |q| error of sampled campaign runs, m, per
    campaign) is optional. ``design``: what the ledger, the frequency analysis and the loop
    chapter were evaluated for (named at the top when it is not the paper's).
    """
    v = _versions()
    built = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    commit = _commit()  # two git calls: once per report
    version_rows = [[k, val] for k, val in v.items()] + [["commit", commit], ["built", built]]
    by_id = {c.id: c for c in claims}
    chapters = (
        _time_domain_section(fig_paths, td, td_captions, by_id) if td is not None else "",
        _robustness_section(fig_paths, mc, mc_accuracy) if mc is not None else "",
        (_real_robot_section(fig_paths, rr, by_id) if rr is not None else "")
        + (_loop_section(fig_paths, loop, claims) if loop is not None else "")
        + _rivals_section(fig_paths, rivals)
        + (_arm_section(arm) if arm is not None else ""),
    )
    body = _body(fig_paths, claims, cmp, params, chapters, version_rows, design)
    labels = frozenset(_LABEL_DEF.findall(body))
    return f"""
#set document(title: "omr_freq report")
#set page(paper: "a4", margin: (x: 2cm, y: 2cm), numbering: "1")
#set text(size: 10pt)
#set heading(numbering: "1.1")
#set par(justify: true)
#show link: it => if type(it.dest) == str {{ underline(it) }} else {{ it }}

#align(center)[
  #text(size: 17pt, weight: "bold")[omr_freq: the SESO paper, computed and checked]
  #v(2pt)
  {_s(_CITATION)}
  #v(2pt)
  #text(size: 9pt)[{_s(f"omr_freq {v['omr_freq']}, commit {commit}, built {built}")}]
]
{_design_note(design)}
{_front_matter(claims, cmp.wo, labels)}
{body}"""


_DESIGN_NOTE = (
    "Every chapter is computed for this design: the ledger, the frequency analysis (Fig. 5), the "
    "robot table, the simulations (the observer x controller matrix, the theorem checks), the "
    "sampled and realistic robot with its sweeps, the robustness campaigns and the loop chapter, "
    "so each verdict says which of the paper's conclusions survive on it. Where a claim or a "
    "table quotes the paper's own numbers (Tables 2-3), they are the paper's robot's (wo = 5 "
    "rad/s), and the claim says so."
)


def _design_note(design: RobotDesign) -> str:
    """For a user's design: the line naming it and what was computed for it (empty for the
    paper's design)."""
    if design.is_paper:
        return ""
    return f"""
#block(stroke: 0.5pt, inset: 6pt, width: 100%)[
*{_tx(design.heading())}* {_tx(_DESIGN_NOTE)}
]"""


def _front_matter(claims: Sequence[Claim], wo: float, labels: frozenset[str]) -> str:
    """The report's opening: the verdict counts and the table of every claim."""
    counts = {k: sum(c.verdict == k for c in claims) for k in ("holds", "partly", "fails")}
    return f"""
#heading(numbering: none, outlined: false)[The paper's claims at a glance]
{len(claims)} claims, in the ledger's order: {_verdict_mark("holds")} {counts["holds"]},
{_verdict_mark("partly")} {counts["partly"]}, {_verdict_mark("fails")} {counts["fails"]}
(observer bandwidth $omega_o = {wo:g}$ rad/s). Each verdict follows from a rule stated before
measuring; every number is computed from the model when this report is built, none is typed in.
_paper_: the paper's number or words; _ours_: our headline number; _p._: the page that shows the
claim (the claim's id links to its entry in the ledger, @ledger, with every measured value).
#v(2pt)
{_front_table(claims, labels)}
#pagebreak(weak: true)
"""


def _body(
    fig_paths: dict[str, str],
    claims: Sequence[Claim],
    cmp: FrequencyComparison,
    params: RobotParams,
    chapters: tuple[str, str, str],
    version_rows: list[list[str]],
    design: RobotDesign = PAPER_DESIGN,
) -> str:
    """Everything after the front table; ``chapters``: time domain, robustness, real robot."""
    seso = derive("seso")
    by_id = {c.id: c for c in claims}
    time_domain, robustness, real_robot = chapters
    return f"""
= What the paper claims
The paper compares three extended state observers for a three-wheeled omnidirectional robot:
the traditional ESO (TESO, driven by the posture error), a reduced-order ESO (RESO, driven by the
velocity error) and the structure-improved ESO (SESO, whose second equation is driven by the
disturbance-estimation error). In the frequency domain (Sec. 4.1, Fig. 5) it claims that SESO has
the lowest high-frequency attenuation (the fastest response, at the price of noise tolerance), that
it reduces the phase lag by more than 60 % against TESO at high frequency, and (Eq. 15) that its
error dynamics have both poles at $-omega_o$. The ledger (@ledger) holds each claim with our
numbers.

= Robot parameters (Sec. 4.2)
{_params_table(params)}

= Derivations (SymPy, from the observer equations) <sec-derivations>
Each observer is given to SymPy only as the equations of Sec. 3.1; the error dynamics, the
characteristic polynomials and all transfer functions below are derived, once with general gains
and once with the bandwidth gains. All gain matrices are diagonal, so each channel $j$ is one scalar
system with inertia $M = M_j$.
{_derivations()}

== How the three relate <sec-relate>
For every observer the derivation gives $hat(F)/T = Q(s)$ and $hat(F)/Y = -M s^k Q(s)$, with $k$ the
number of integrations from force to the measured signal, so each observer computes
$ hat(F) = Q(s) (tau - M s^k y), quad Q_"TESO" = (omega_o/(s + omega_o))^3, quad
  Q_"RESO" = (omega_o/(s + omega_o))^2, quad Q_"SESO" = omega_o/(s + omega_o): $
a low-pass filter of the inverse-dynamics force. They differ only in the filter's order. With
bandwidth gains SESO's realization has exactly RESO's state matrices and adds a direct
feed-through of the velocity innovation, $D_r = {to_typst(seso.realization_wo.D)}$: this is why its
noise gain does not roll off.

= Frequency domain (Fig. 5 and beyond) <sec-frequency>
#figure(image("{fig_paths["bode"]}", width: 88%),
  caption: [Bode diagrams of $F -> hat(F)$ at $omega_o = {cmp.wo:g}$ rad/s (Fig. 5). Phase unwrapped
  from the poles and zeros.]) <fig-bode>
{_frequency_table(cmp)}
The -3 dB bandwidth is the first frequency where $|G|$ is $1/sqrt(2)$ of its DC value. Step metrics
use an explicit horizon of $30/omega_o$.
#figure(image("{fig_paths["reduction"]}", width: 80%),
  caption: [Phase-lag reduction against TESO. With all poles at $-omega_o$ the lag is
  $k arctan(omega/omega_o)$, so the reductions are constant: 1 - 1/3 for SESO, 1 - 2/3 for
  RESO.]) <fig-reduction>
#figure(image("{fig_paths["step"]}", width: 80%),
  caption: [Response of $hat(F)$ to a unit step of $F$; dots mark the 10-90 % rise
  times.]) <fig-step>
#figure(image("{fig_paths["sweep"]}", width: 80%),
  caption: [Bandwidth and phase at 10 rad/s as functions of $omega_o$: the ordering holds for every
  $omega_o$.]) <fig-sweep>

== Noise sensitivity: the drawback the paper names but does not quantify <sec-noise>
#figure(image("{fig_paths["noise"]}", width: 100%),
  caption: [Measurement noise to $hat(F)$. Left: noise on the signal each observer is driven by
  (position for TESO, velocity for RESO and SESO). Right: position noise with velocity formed as
  $s q$.]) <fig-noise>
SESO's noise gain tends to $M omega_o$ = {_num(cmp["seso"].noise_hf_gain, 4)} N s/m at high
frequency (a constant: white velocity noise passes unattenuated into $hat(F)$), while TESO's and
RESO's fall at -20 dB/decade. If velocity is formed by differentiating position, SESO's gain to
position noise grows without bound (+20 dB/decade); a real robot needs the velocity filter the
paper's experiments used.

{_noise_claims_text(by_id, design)}

{time_domain}
{robustness}
{real_robot}
= Claims ledger: rules, explanations and every measured value <ledger>
{_ledger(claims)}

= Build
{_table(["item", "value"], version_rows, columns="(auto, auto)")}
"""


def _report_figures(
    cmp: FrequencyComparison,
    sweep: object,
    td: TimeDomainResults,
    rr: RealRobotResults,
    mc: dict[str, CampaignResult],
    loop: LoopChapter,
) -> tuple[dict[str, Figure], Captions]:
    """Every figure of the report by key but the rivals' (:func:`_rivals_chapter`), and the
    time-domain figures' captions."""
    td_figs, td_captions = _time_domain_figures(td)
    rr_figs = _real_robot_figures(rr)
    mc_figs = {f"mc_{name}": figures.campaign_boxplots(r) for name, r in mc.items()}
    figs = (
        td_figs
        | rr_figs
        | mc_figs
        | {
            "bode": figures.bode_comparison(cmp),
            "reduction": figures.phase_lag_reduction(cmp),
            "step": figures.step_comparison(cmp),
            "noise": figures.noise_gain(cmp),
            "sweep": figures.wo_sweep(sweep),
        }
        | _loop_figures(loop)
    )
    return figs, td_captions


@one_blas_thread
def build_report(
    out: str | Path = "reports/omr_freq_report.pdf",
    wo: float | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    design: RobotDesign | None = None,
) -> Path:
    """Compute everything, draw the figures and write the PDF report to ``out`` atomically.

    Parameters
    ----------
    out
        Destination path of the PDF.
    wo
        Observer bandwidth in rad/s (the paper's 5 when None); a shorthand for
        ``design=RobotDesign(wo=wo)``.
    progress
        Called with a short message at each stage (the CLI prints them).
    design
        The robot, wo and LPD gains the ledger, the frequency analysis, the robot table and the
        loop chapter are evaluated for (default the paper's); the report names it at the top.

    Raises
    ------
    ParameterError
        If ``out`` cannot be written, ``wo`` is invalid or contradicts ``design``.
    ReportError
        If typst fails; no file is left at ``out``.
    """
    out = check_writable(out)
    design = resolve_design(wo, design)
    say = progress or (lambda _msg: None)
    with tempfile.TemporaryDirectory(prefix="omr_freq_report_", ignore_cleanup_errors=True) as tmp:
        tmpdir = Path(tmp)
        rv_future = _start_rivals(design, tmpdir)
        try:
            return _build(out, design, say, tmpdir, rv_future)
        except BaseException:
            if rv_future is not None:
                abandon(rv_future)  # not left running (and waited for at exit) after a failure
            raise


def _start_rivals(design: RobotDesign, directory: Path) -> Future | None:
    """The rivals' chapter is a third of the work and needs nothing else: a pool worker computes
    it and draws its figures while this process does the rest (the other worker takes the
    campaigns' chunks). None (computed here, later) for a design that cannot be sent to it."""
    try:
        pickle.dumps(design)
    except Exception:  # a user's robot class defined where pickle cannot find it
        return None
    return default_executor().submit(_rivals_chapter, design, directory)


def _rivals_here_or_there(
    future: Future | None, design: RobotDesign, directory: Path
) -> tuple[RivalsResults, dict[str, str]]:
    """The worker's rivals chapter; computed in this process if there is no worker's, or it
    failed in any way (a dead worker, a result that does not unpickle, an error of the chapter's
    own, which is then raised from here)."""
    if future is not None:
        try:
            return future.result()
        except Exception:  # recomputed below, where its error (if any) is raised
            pass
    return _rivals_chapter(design, directory)


def _build(
    out: Path, design: RobotDesign, say: Callable[[str], None], tmpdir: Path,
    rv_future: Future | None,
) -> Path:  # fmt: skip
    """:func:`build_report`'s work inside its temporary directory."""
    import typst

    params = design.robot
    say("deriving and analysing the observers")
    cmp = compare(design.wo, params=params)
    sweep = sweep_wo(np.logspace(-1, 3, 25), params=params)
    say("evaluating the claims ledger (simulates the time-domain scenarios)")
    claims = evaluate_claims(progress=lambda cid: say(f"  claim {cid}"), design=design)
    say("running the observer x controller matrix and the theorem checks")
    td = experiments.time_domain(design)
    say("discrete observers, the noise trade-off and the sampled-data robot")
    rr = experiments.real_robot(design=design)
    say("robustness campaigns (compiled loop)")
    mc = experiments.robustness(progress=say, design=design)
    mc_acc = experiments.campaign_accuracy(mc, _ACCURACY_RUNS)
    say("loop margins, delay limits, choosing wo")
    loop = loop_chapter(design)
    say("the two-link arm (its own scenarios)")
    arm = arm_results()
    say("drawing figures")
    figs, td_captions = _report_figures(cmp, sweep, td, rr, mc, loop)
    paths = {key: path.name for key, path in figures.save_many(figs, tmpdir).items()}
    say("the paper's rivals (computed alongside, in a worker process)")
    rv, rv_paths = _rivals_here_or_there(rv_future, design, tmpdir)
    src = tmpdir / "report.typ"
    src.write_text(
        typst_source(
            paths | rv_paths, claims, cmp, params, td, rr, mc, td_captions, mc_acc, loop,
            design, rv, arm,
        ),
        encoding="utf-8",
    )  # fmt: skip
    say("compiling the PDF with typst")
    with atomic_path(out) as tmp_pdf:
        try:
            typst.compile(str(src), output=str(tmp_pdf), root=str(tmpdir))
        except Exception as exc:  # typst raises its own error types
            raise ReportError(f"typst could not compile the report: {exc}") from exc
    return out
