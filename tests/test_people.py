"""Made for people (issue 16), the command line: ``--version``, names in any case, a repeated
option refused, options that cannot matter said on stderr, ``--jobs`` on every core, ``--plot``
saying what it wrote; and every public name keeping its type whatever is imported."""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import tomllib
from pathlib import Path

import pytest

import omr_freq
from omr_freq.cli import build_parser, main

ROOT = Path(__file__).resolve().parents[1]


def _one_error_line(capsys: pytest.CaptureFixture) -> str:
    captured = capsys.readouterr()
    err = captured.err
    assert "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1, f"more than one line: {err!r}"
    assert captured.out == "", "no output for a refused command"
    return err


# --- 1. --version ---------------------------------------------------------------------------


def test_version(capsys: pytest.CaptureFixture) -> None:
    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.strip() == f"omr-freq {omr_freq.__version__}", out
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert omr_freq.__version__ == pyproject["project"]["version"], "version out of step"


def test_version_starts_without_python_control() -> None:
    """Building the parser (``--version``, ``--help``) imports neither python-control nor
    matplotlib: a fresh interpreter answers ``--version`` in well under a second."""
    import subprocess
    import sys

    code = (
        "import sys; from omr_freq.cli import main; assert main(['--version']) == 0; "
        "print(sorted(m for m in ('control', 'matplotlib') if m in sys.modules))"
    )
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", code],
        check=False,
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[-1] == "[]", out.stdout


def test_help_returns_0(capsys: pytest.CaptureFixture) -> None:
    """--help ends main() with 0 (no SystemExit for an in-process caller) and mentions
    --version and the cores of --jobs."""
    assert main(["--help"]) == 0
    assert "--version" in capsys.readouterr().out
    assert main(["montecarlo", "--help"]) == 0
    assert "os.cpu_count()" in " ".join(capsys.readouterr().out.split())


# --- 2. names in any case -------------------------------------------------------------------


@pytest.mark.parametrize("spelled", ["SESO", "Seso", "seso"])
def test_observer_name_any_case(spelled: str, capsys: pytest.CaptureFixture) -> None:
    assert main(["tf", spelled, "--wo", "5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["observer"] == "seso"


def test_simulate_names_any_case(capsys: pytest.CaptureFixture) -> None:
    argv = ["simulate", "Peaking-Posture", "--observer", "TESO", "--controller", "LPD", "--json"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert (data["scenario"], data["observer"], data["controller"]) == (
        "peaking-posture",
        "teso",
        "lpd",
    ), data


def test_margins_and_export_names_any_case(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["margins", "--observer", "RESO", "--channel", "x", "--json"]) == 0
    assert [m["observer"] for m in json.loads(capsys.readouterr().out)["margins"]] == ["reso"]
    assert main(["margins", "--observer", "ALL", "--channel", "x", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["margins"]) == 3
    out = tmp_path / "o.h"
    argv = ["export-c", "Teso", "--wo", "5", "--ts", "0.01", "--design", "current"]
    assert main([*argv, "--out", str(out)]) == 0
    assert "TESO" in capsys.readouterr().out and out.exists()


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (
            ["tf", "XESO"],
            "invalid choice: 'XESO' (choose from 'teso', 'reso', 'seso', 'geso', 'tvgeso', "
            "'faleso', 'cascade')",
        ),
        (["simulate", "circle", "--observer", "Xeso"], "argument --observer: invalid choice"),
        (["simulate", "circle", "--controller", "PID"], "invalid choice: 'PID'"),
        (["simulate", "NOPE"], "`scenario` must be one of 'peaking-posture'"),
        (["montecarlo", "Nope", "--runs", "2"], "got 'Nope'"),
    ],
)
def test_unknown_names_still_refused(argv, match, capsys: pytest.CaptureFixture) -> None:
    """The error names the argument, the value as typed and the valid choices."""
    assert main(argv) == 2
    err = _one_error_line(capsys)
    assert match in err, err


# --- 3. a repeated single-valued option -------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "flag"),
    [
        (["simulate", "circle", "--observer", "teso", "--observer", "seso"], "--observer"),
        (["simulate", "circle", "--seed", "1", "--seed", "1"], "--seed"),
        (["tf", "seso", "--wo", "5", "--wo", "6"], "--wo"),
        (["montecarlo", "circle", "--runs", "2", "--runs", "3"], "--runs"),
        (["margins", "--ts", "0.01", "--channel", "x", "--ts", "0.02"], "--ts"),
        (["simulate", "circle", "--noise-mm", "1", "--noise-mm", "2"], "--noise-mm"),
    ],
)
def test_repeated_option_is_an_error(argv, flag: str, capsys: pytest.CaptureFixture) -> None:
    assert main(argv) == 2
    err = _one_error_line(capsys)
    assert f"argument {flag}: given more than once" in err and "give it once" in err, err


def test_repeated_option_names_both_values(capsys: pytest.CaptureFixture) -> None:
    assert main(["simulate", "circle", "--observer", "teso", "--observer", "SESO"]) == 2
    assert "('teso', then 'seso')" in capsys.readouterr().err


def test_flags_and_single_use_stay_accepted() -> None:
    """A value-taking option given once parses as before; an on/off flag may be repeated (it
    carries no value to lose)."""
    args = build_parser().parse_args(["simulate", "circle", "--observer", "teso", "--json"])
    assert args.observer == "teso" and args.json
    args = build_parser().parse_args(["simulate", "circle", "--json", "--json"])
    assert args.json
    # The parser can be used twice: what was given is recorded per parse, not per parser.
    parser = build_parser()
    for _ in range(2):
        assert parser.parse_args(["tf", "seso", "--wo", "5"]).wo == 5.0


def test_repeatable_options_stay_repeatable() -> None:
    """The once-only rule is the ``store`` action's: an option made repeatable on purpose
    (``append``, ``count``) on the same parser class keeps collecting."""
    from omr_freq.cli import _Parser, _UsageError

    p = _Parser(prog="t")
    p.add_argument("--one")
    p.add_argument("--many", action="append")
    p.add_argument("-v", action="count", default=0)
    args = p.parse_args(["--many", "a", "--many", "b", "-v", "-v", "--one", "x"])
    assert (args.many, args.v, args.one) == (["a", "b"], 2, "x")
    with pytest.raises(_UsageError, match="argument --one: given more than once"):
        p.parse_args(["--one", "x", "--one", "y"])


# --- 4. options that cannot affect the run ----------------------------------------------------


def _stderr_lines(capsys: pytest.CaptureFixture) -> list[str]:
    return capsys.readouterr().err.strip().splitlines()


def test_seed_on_an_unseeded_scenario_warns(capsys: pytest.CaptureFixture) -> None:
    assert main(["simulate", "peaking-posture", "--seed", "5", "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["scenario"] == "peaking-posture", "the run went on"
    err = captured.err
    assert "warning: `--seed` 5 has no effect" in err and "no random disturbance" in err, err
    assert "'stochastic'" in err, "names the scenario that has one"


def test_seed_where_it_matters_is_quiet(capsys: pytest.CaptureFixture) -> None:
    assert main(["simulate", "stochastic", "--seed", "5", "--json"]) == 0
    assert capsys.readouterr().err == ""
    # Sensor noise is drawn from the seed: no warning on the sampled loop with noise.
    assert main(["simulate", "peaking-posture", "--seed", "5", "--noise-mm", "1", "--json"]) == 0
    assert "--seed" not in capsys.readouterr().err


def test_seed_default_is_quiet(capsys: pytest.CaptureFixture) -> None:
    assert main(["simulate", "peaking-posture", "--json"]) == 0
    assert capsys.readouterr().err == ""


def test_implicit_sampled_loop_is_said_once(capsys: pytest.CaptureFixture) -> None:
    assert main(["simulate", "peaking-posture", "--mismatch", "0.1", "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["sampled"]["Ts"] == 0.01
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, lines
    assert "--mismatch switches to the sampled-data loop: Ts = 0.01 s" in lines[0], lines


def test_explicit_ts_needs_no_note(capsys: pytest.CaptureFixture) -> None:
    assert main(["simulate", "peaking-posture", "--mismatch", "0.1", "--ts", "0.01", "--json"]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    ("argv", "parts"),
    [
        (["simulate", "peaking-posture", "--allow-unstable"], ["`--allow-unstable` has no effect"]),
        (
            ["simulate", "peaking-posture", "--ts", "0.01", "--friction", "5"],
            ["`--friction` has no effect on 'peaking-posture'", "no wheels"],
        ),
        (
            ["simulate", "peaking-posture", "--ts", "0.01", "--backend", "scipy"],
            ["`--backend` scipy has no effect", "sampled-data loop"],
        ),
        (["tf", "seso", "--kp", "3"], ["`--kp`: no effect without `--pid`"]),
        (["tf", "seso", "--pid", "--channel", "y"], ["`--channel`: no effect without `--wo`"]),
        (["tf", "seso", "--pid", "--latex"], ["`--latex` has no effect with `--pid`"]),
        (
            ["margins", "--observer", "seso", "--channel", "x", "--design", "tustin"],
            ["`--design` tustin has no effect without `--ts`"],
        ),
    ],
)
def test_ignored_option_warns_and_the_run_goes_on(
    argv, parts, capsys: pytest.CaptureFixture
) -> None:
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert captured.out, "the run went on"
    for part in parts:
        assert part in captured.err, f"{part!r} missing from {captured.err!r}"
    assert "Traceback" not in captured.err


def test_options_that_matter_stay_quiet(capsys: pytest.CaptureFixture) -> None:
    quiet = [
        ["tf", "seso", "--pid", "--wo", "5", "--kp", "3", "--channel", "y"],
        ["margins", "--observer", "seso", "--channel", "x", "--ts", "0.01", "--design", "tustin"],
        ["simulate", "peaking-posture", "--backend", "scipy", "--json"],
    ]
    for argv in quiet:
        assert main(argv) == 0, argv
        assert capsys.readouterr().err == "", argv


def test_montecarlo_says_the_same(capsys: pytest.CaptureFixture) -> None:
    """montecarlo shares the realism options, and what they say (notes hush with --quiet,
    warnings do not)."""
    argv = ["montecarlo", "Peaking-Posture", "--runs", "1", "--jobs", "1", "--json"]
    assert main([*argv, "--allow-unstable"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["scenario"] == "peaking-posture"
    assert "`--allow-unstable` has no effect" in captured.err, captured.err
    assert main([*argv, "--saturation", "3", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "`--saturation` has no effect" in err and "switches" not in err, err


# --- 5. --jobs on every core ------------------------------------------------------------------


def test_default_pool_has_a_worker_per_core(monkeypatch: pytest.MonkeyPatch) -> None:
    from omr_freq.campaigns import runner

    made: list[int] = []
    monkeypatch.setattr(runner, "_POOL", {})
    monkeypatch.setattr(runner.os, "cpu_count", lambda: 7)
    monkeypatch.setattr(runner, "_new_pool", lambda n: made.append(n) or "pool")
    monkeypatch.setattr(runner.atexit, "register", lambda f: f)
    assert runner.default_executor() == "pool" and made == [7]


# --- 6. --plot says what it wrote -------------------------------------------------------------


def test_simulate_plot_says_wrote(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "run.svg"
    argv = ["simulate", "peaking-posture", "--observer", "seso", "--json", "--plot", str(out)]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["observer"] == "seso", "stdout stays pure JSON"
    assert captured.err.strip() == f"wrote {out}", captured.err
    assert out.stat().st_size > 1000


# --- 7. every public name keeps its type --------------------------------------------------------


def _misbound() -> list[str]:
    """Names of ``omr_freq.__all__`` that are not the object their defining module holds."""
    wrong = []
    for name in omr_freq.__all__:
        got = getattr(omr_freq, name)
        if name == "__version__":
            ok = isinstance(got, str)
        else:
            home = importlib.import_module(f"omr_freq.{omr_freq._WHERE[name]}")
            ok = got is getattr(home, name)
        if not ok:
            wrong.append(f"{name}: {type(got).__name__}")
    return wrong


def test_public_names_keep_their_type_after_every_import() -> None:
    """After ``omr_freq.run_scenario(...)`` ``omr_freq.simulate`` was the submodule
    ``omr_freq.simulate`` (an import rebinds the package attribute): now no submodule shadows a
    public name, whatever is imported first and whether the name was looked up before."""
    assert _misbound() == []  # looked up before the imports (cached by __getattr__)
    names = [m.name for m in pkgutil.walk_packages(omr_freq.__path__, "omr_freq.")]
    for name in names:
        if name.rsplit(".", 1)[-1] != "__main__":  # __main__ runs the command line
            importlib.import_module(name)
    assert _misbound() == []
    shadows = {n.split(".")[1] for n in names} & set(omr_freq.__all__)
    assert not shadows, f"submodules named like public names: {sorted(shadows)}"


def test_the_type_check_sees_a_rebound_name(monkeypatch: pytest.MonkeyPatch) -> None:
    """The check above would catch the trap: a submodule bound over a public function."""
    monkeypatch.setattr(omr_freq, "simulate", importlib.import_module("omr_freq.sim"))
    assert _misbound() == ["simulate: module"]


@pytest.mark.parametrize(("observer", "wo"), [("teso", 2.5), ("reso", 0.3), ("seso", 2.5)])
def test_tf_at_a_given_wo_is_gain_over_monic_factors(observer, wo, capsys) -> None:
    """`tf NAME --wo W` prints each function as gain x monic factors, the numbers as typed
    (`2.5/(s + 2.5)`, not `5/(2*s + 5)`), and what it prints equals the derivation at that wo."""
    import sympy as sp

    from omr_freq.symbolic.derivation import SYMBOLS, derive

    assert main(["tf", observer, "--wo", str(wo), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    d = derive(observer)
    s, lam, M = SYMBOLS["s"], SYMBOLS["lambda"], SYMBOLS["M"]
    for key, exact in (("disturbance_tf", d.disturbance_tf_wo), ("char_poly", d.char_poly_wo),
                       ("measurement_tf", d.measurement_tf_wo)):  # fmt: skip
        text = out[key].replace("lambda", "lam")  # a Python keyword: sympify cannot read it
        printed = sp.sympify(text, locals={"s": s, "lam": lam, "M": M})
        want = exact.subs(SYMBOLS["wo"], sp.nsimplify(wo))
        assert sp.simplify(sp.nsimplify(printed) - want) == 0, f"{key}: {out[key]}"
        den = sp.fraction(sp.together(printed))[1]
        var = lam if key == "char_poly" else s
        if den.has(var):
            assert float(sp.Poly(den, var).LC()) == 1.0, f"{key}: denominator not monic: {out[key]}"
    assert f"(s + {wo:g})" in out["disturbance_tf"], out["disturbance_tf"]


@pytest.mark.parametrize(
    ("argv", "flag", "name"),
    [
        (["simulate", "circle", "--noise-mm", "-1"], "--noise-mm", "sigma_xy_mm"),
        (["simulate", "circle", "--cutoff=-3"], "--cutoff", "cutoff_rad_s"),
        (["simulate", "circle", "--delay", "-2"], "--delay", "delay_samples"),
        (["margins", "--ts", "0.01", "--delay-samples", "-1"], "--delay-samples", "delay_samples"),
        (["tune", "--observer", "seso", "--noise-mm", "-1"], "--noise-mm", "noise_mm"),
    ],
)
def test_errors_name_the_flag_typed(argv, flag, name, capsys) -> None:
    """A bad value is reported under the flag the user typed, not the library's parameter."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"`{flag}`" in err and f"`{name}`" not in err, err


def test_claims_progress_bar_only_on_a_terminal(monkeypatch, capsys) -> None:
    """`claims` shows a progress bar naming each claim on a terminal, none otherwise or with
    --quiet (the frequency-domain part here: the bar's logic is the same)."""
    from omr_freq import cli
    from omr_freq.studies.ren2020 import claims

    seen = []
    monkeypatch.setattr(claims, "CLAIM_IDS", claims.CLAIM_IDS[:3])
    real = claims.evaluate_claims

    def few(wo=None, time_domain=True, progress=None, design=None):
        return real(
            wo, time_domain=False, progress=lambda c: (seen.append(c), progress(c)), design=design
        )

    monkeypatch.setattr(claims, "evaluate_claims", few)
    monkeypatch.setattr(cli.sys.stderr, "isatty", lambda: True, raising=False)
    assert main(["claims", "--json"]) == 0
    err = capsys.readouterr().err
    assert "claims" in err and seen[-1] in err, err
    assert main(["claims", "--json", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_claims_wo_reaches_every_claim(monkeypatch, capsys) -> None:
    """`claims --wo 10` evaluates the whole ledger at wo = 10 (tests/test_claims_design.py checks
    the time-domain numbers): no note that it reaches only part, and the config says so."""
    from omr_freq.studies.ren2020 import claims

    real = claims.evaluate_claims
    monkeypatch.setattr(
        claims,
        "evaluate_claims",
        lambda wo=None, time_domain=True, progress=None, design=None: real(
            wo, False, design=design
        ),
    )
    assert main(["claims", "--wo", "10", "--json"]) == 0
    cap = capsys.readouterr()
    assert "applies to" not in cap.err, cap.err
    out = json.loads(cap.out)
    assert out["config"]["wo"] == 10.0
    assert out["config"]["wo_applies_to"] == [c["id"] for c in out["claims"]]


def test_tf_says_it_is_deriving_only_on_a_terminal(monkeypatch, capsys) -> None:
    """`tf geso --extended-order 4` (the slowest derivation) says so on stderr on a terminal,
    stays silent with --quiet, off a terminal and for the paper's fast three; stdout is the
    same either way."""
    from omr_freq import cli

    argv = ["tf", "geso", "--extended-order", "4"]
    assert main(argv) == 0  # pytest's stderr is not a terminal
    quiet_off_terminal = capsys.readouterr()
    assert quiet_off_terminal.err == "", quiet_off_terminal.err
    monkeypatch.setattr(cli.sys.stderr, "isatty", lambda: True, raising=False)
    assert main(argv) == 0
    said = capsys.readouterr()
    assert said.err == "[tf] deriving GESO (m = 4) ...\n", said.err
    assert said.out == quiet_off_terminal.out
    assert main(["tf", "cascade", "--cascade-ratio", "2.5"]) == 0
    assert capsys.readouterr().err == "[tf] deriving CASCADE (ratio = 2.5) ...\n"
    assert main([*argv, "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert main(["tf", "teso"]) == 0
    assert capsys.readouterr().err == ""


def test_simulate_out_csv_is_the_result_and_json_has_every_unit(tmp_path, capsys):
    import numpy as np
    import pandas as pd

    from omr_freq.studies.ren2020.scenarios import run_scenario

    csv, js = tmp_path / "run.csv", tmp_path / "run.json"
    assert main(["simulate", "peaking-posture", "--out", str(csv)]) == 0
    assert f"wrote {csv}" in capsys.readouterr().err
    assert main(["simulate", "peaking-posture", "--out", str(js), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    frame = pd.read_csv(csv, index_col="t")
    want = run_scenario("peaking-posture", "seso", None).to_pandas()
    assert list(frame.columns) == list(want.columns)
    np.testing.assert_allclose(frame.to_numpy(), want.to_numpy(), rtol=1e-15, atol=0)
    doc = json.loads(js.read_text())
    assert {k: doc[k] for k in printed} == printed  # the --json record, and the signals
    assert set(doc["signal_units"]) == set(doc["signals"]) == {"t", *want.columns}
    assert doc["signal_units"]["F_hat_x"] == "N" and doc["signal_units"]["e_dot_x"] == "m/s"
    assert len(doc["signals"]["t"]) == len(want.index)


def test_simulate_out_refuses_another_suffix_before_running(tmp_path, capsys):
    assert main(["simulate", "circle", "--out", str(tmp_path / "run.txt")]) == 2
    err = capsys.readouterr().err
    assert "`--out` must end in .csv, .json" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["bode", "--out", "{tmp}/b.png"], "[bode] deriving teso, reso, seso and drawing"),
        (["margins", "--observer", "seso", "--json"], "[margins] the loops' margins"),
    ],
)
def test_slow_commands_say_what_they_do_on_a_terminal(monkeypatch, capsys, tmp_path, argv, line):
    """Commands of a few seconds print one line on stderr on a terminal, none with --quiet."""
    from omr_freq import cli

    argv = [a.format(tmp=tmp_path) for a in argv]
    monkeypatch.setattr(cli.sys.stderr, "isatty", lambda: True, raising=False)
    assert main(argv) == 0
    assert capsys.readouterr().err.startswith(line)
    assert main([*argv, "--quiet"]) == 0
    assert line not in capsys.readouterr().err
