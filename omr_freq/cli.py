"""``omr-freq``: one thin subcommand per stage. Bad input exits 2 with a one-line message.

Subcommands: ``claims``, ``tf``, ``bode``, ``simulate``, ``montecarlo``, ``report``, ``margins``,
``tune``, ``export-c``.
``main(argv) -> int`` is the entry point the tests call; ``python -m omr_freq`` and the
``omr-freq`` script both end here. A reader that closes the pipe early (``omr-freq ... | head``)
ends the program quietly, as Unix tools do: no message, exit status 141 (128 + SIGPIPE).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from omr_freq import __version__
from omr_freq.errors import OmrFreqError
from omr_freq.params import ALL_OBSERVERS, OBSERVERS, RIVALS, check_wo
from omr_freq.threads import limit_blas_threads

__all__ = ["build_parser", "main"]

#: The controllers' names on the command line.
_CONTROLLERS = ("lpd", "npd")


class _UsageError(Exception):
    """argparse's own complaints, turned into exit code 2 without printing usage twice."""


class _Exit(Exception):
    """``--help`` or ``--version`` done: :func:`main` returns ``status`` (no ``SystemExit``)."""

    def __init__(self, status: int) -> None:
        self.status = status
        super().__init__(status)


#: The namespace attribute mapping each value-taking option given (its ``dest``) to the flag typed.
_GIVEN = "_given_options"


class _StoreOnce(argparse._StoreAction):
    """``store`` that refuses a second value: ``--observer teso --observer seso`` used to keep
    the last one silently. Records what was given (:func:`_given`)."""

    def __call__(self, parser, namespace, values, option_string=None):  # type: ignore[no-untyped-def]
        given = vars(namespace).setdefault(_GIVEN, {})
        if option_string is not None and self.dest in given:
            before = getattr(namespace, self.dest)
            raise argparse.ArgumentError(
                self,
                f"given more than once ({str(before)!r}, then {str(values)!r}); it takes one "
                "value: give it once",
            )
        given[self.dest] = option_string or self.dest
        setattr(namespace, self.dest, values)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _UsageError(message)

    def exit(self, status: int = 0, message: str | None = None) -> None:  # type: ignore[override]
        if message:
            self._print_message(message, sys.stderr)
        raise _Exit(status)


def _given(args: argparse.Namespace, dest: str) -> bool:
    """Whether the value-taking option ``dest`` was given on the command line."""
    return dest in getattr(args, _GIVEN, {})


def _canonical(text: str, choices: Sequence[str]) -> str:
    """The choice ``text`` names whatever its case (``SESO`` -> ``seso``); ``text`` itself when
    it names none, so the error shows what was typed."""
    folded = {c.casefold(): c for c in choices}
    return folded.get(text.casefold(), text)


def _name(choices: Sequence[str]):  # type: ignore[no-untyped-def]
    """An argparse ``type`` accepting ``choices`` in any case (the value kept is canonical)."""

    def convert(text: str) -> str:
        return _canonical(text, choices)

    return convert


def _warn(message: str) -> None:
    """An option that cannot affect the run: say so on stderr, and go on."""
    print(f"omr-freq: warning: {message}", file=sys.stderr)


def _note(message: str) -> None:
    """Something the options implied (an implicit switch): one line on stderr."""
    print(f"omr-freq: note: {message}", file=sys.stderr)


def _wo(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"`--wo` must be a positive finite number in rad/s, got {text!r}"
        ) from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(
            f"`--wo` must be a positive finite number in rad/s, got {text!r}"
        )
    return check_wo(value)


def _add_simulate(sub: argparse._SubParsersAction) -> None:
    """The ``simulate`` subcommand and its "robot as built" options."""
    sm = sub.add_parser("simulate", help="run one of the paper's time-domain scenarios")
    sm.add_argument(
        "scenario",
        help="peaking-posture, peaking-velocity, sinusoid, stochastic, circle or square; the "
        "two-link arm's arm-step or arm-track",
    )
    sm.add_argument(
        "--observer",
        type=_name(ALL_OBSERVERS),
        choices=ALL_OBSERVERS,
        default=None,
        help="observer: one of the paper's three or a rival (geso, tvgeso, faleso, cascade; "
        "continuous loop only); default the scenario's, SESO",
    )
    sm.add_argument(
        "--controller",
        type=_name(_CONTROLLERS),
        choices=_CONTROLLERS,
        default=None,
        help="controller (default: the scenario's)",
    )
    sm.add_argument("--seed", type=int, default=None, help="seed of the random disturbance")
    sm.add_argument(
        "--backend",
        choices=("numba", "scipy", "control"),
        default="numba",
        help="numba (compiled, default), scipy (solve_ivp on the same right-hand side) or control "
        "(python-control blocks; continuous robot loops only)",
    )
    sm.add_argument("--json", action="store_true", help="print the metrics as JSON")
    sm.add_argument(
        "--plot", type=Path, default=None, help="write a figure of the run (.png, .svg or .pdf)"
    )
    sm.add_argument(
        "--out", type=Path, default=None, metavar="FILE",
        help="write every signal of the run on its time grid: .csv (one column per signal, "
        "t first) or .json (the --json record with the signals and their units)",
    )  # fmt: skip
    _add_knobs(sm)
    sm.add_argument(
        "--duration",
        type=float,
        default=None,
        help="final time in s, at most the scenario's (default: the scenario's)",
    )
    _add_realism(sm, 'run an unstable sampled loop anyway (JSON: "stable": false)')
    _add_rival_options(sm, tuple(_RIVAL_OPTIONS))


def _add_knobs(parser: argparse.ArgumentParser) -> None:
    """``--robot``, ``--wo``, ``--kp``, ``--kd`` of ``simulate`` and ``montecarlo``: the
    command line wins over the robot file, which wins over the scenario's values."""
    k = parser.add_argument_group(
        "your robot and design",
        "a value given here wins over the robot file's, which wins over the scenario's",
    )
    k.add_argument(
        "--robot",
        type=Path,
        default=None,
        metavar="FILE",
        help="robot file (TOML: [robot], [observer] wo, [controller] kind, kp, kd)",
    )
    k.add_argument("--wo", type=_wo, default=None,
                   help="observer bandwidth in rad/s (default: the scenario's, 5)")  # fmt: skip
    k.add_argument("--kp", type=float, default=None,
                   help="LPD gain kp in 1/s^2 (default: the scenario's LPD)")  # fmt: skip
    k.add_argument("--kd", type=float, default=None,
                   help="LPD gain kd in 1/s (default: the scenario's LPD)")  # fmt: skip


def _add_realism(parser: argparse.ArgumentParser, allow_help: str) -> None:
    """The "robot as built" options of ``simulate`` and ``montecarlo`` (:func:`_real_config`)."""
    real = parser.add_argument_group(
        "the robot as built",
        "any of these runs the sampled-data loop (discrete observer, zero-order hold on u); "
        "--realistic sets OptiTrack noise (2 mm), a 30 rad/s velocity filter, 24 V saturation, "
        "5 N + 2 N s/m wheel friction and a 10 % model mismatch; each option overrides it. "
        "An unstable sampled loop (linearized at the nominal robot) is refused unless "
        "--allow-unstable is given",
    )
    real.add_argument("--realistic", action="store_true", help="the realistic robot")
    real.add_argument("--ts", type=float, default=None, help="sample time in s (default 0.01)")
    real.add_argument("--design", default=None,
                      choices=("zoh", "euler", "tustin", "current", "predictive"),
                      help="discrete observer (default current)")  # fmt: skip
    real.add_argument("--delay", type=int, default=None, help="transport delay in samples")
    real.add_argument("--noise-mm", type=float, default=None,
                      help="position noise std in mm (heading: the same over L0)")  # fmt: skip
    real.add_argument("--cutoff", type=float, default=None,
                      help="velocity from a filtered difference, cut-off in rad/s")  # fmt: skip
    real.add_argument("--friction", type=float, default=None,
                      help="Coulomb friction per wheel in N (viscous 2 N s/m if > 0)")  # fmt: skip
    real.add_argument("--saturation", type=float, default=None,
                      help="wheel voltage limit in V (0: none)")  # fmt: skip
    real.add_argument("--mismatch", type=float, default=None,
                      help="relative plant error of m, Iv and p1 (e.g. 0.1)")  # fmt: skip
    real.add_argument("--allow-unstable", action="store_true", help=allow_help)


#: The rival each of its options belongs to: the fields of
#: :class:`~omr_freq.observers.tuning.ObserverTuning`, set by ``--extended-order`` and so on.
_RIVAL_OPTIONS = {
    "extended_order": "geso",
    "cascade_ratio": "cascade",
    "tv_start_fraction": "tvgeso",
    "tv_rate": "tvgeso",
    "fal_alpha": "faleso",
    "fal_delta": "faleso",
}
#: The options of the linear rivals (those with transfer functions).
_LINEAR_RIVAL_OPTIONS = ("extended_order", "cascade_ratio")
_RIVAL_HELP = {
    "extended_order": ("N", "geso: number of extended states, 1 (TESO) to 4 (default 2)"),
    "cascade_ratio": ("R", "cascade: level 2's bandwidth over level 1's wo (default 2)"),
    "tv_start_fraction": ("F", "tvgeso: wo(0) = F wo, F in (0, 1] (default 0.1)"),
    "tv_rate": ("A", "tvgeso: growth rate in 1/s of wo(t) = min(wo(0) e^(A t), wo) (default 5)"),
    "fal_alpha": (("A2", "A3"), "faleso: fal exponents of the 2nd and 3rd corrections, in "
                  "(0, 1] (default 0.5 0.25)"),
    "fal_delta": ("D", "faleso: fal's linear-zone half-width in m or rad (default 0.01)"),
}  # fmt: skip


def _add_rival_options(parser: argparse.ArgumentParser, fields: Sequence[str]) -> None:
    """The rivals' options (each for one rival; see :data:`_RIVAL_OPTIONS`)."""
    g = parser.add_argument_group("rival observers")
    for f in fields:
        metavar, text = _RIVAL_HELP[f]
        kind = int if f == "extended_order" else float
        nargs = 2 if f == "fal_alpha" else None
        g.add_argument(
            "--" + f.replace("_", "-"), type=kind, nargs=nargs, default=None, metavar=metavar,
            help=text,
        )  # fmt: skip


def _tuning(args: argparse.Namespace, observers: Sequence[str]) -> object:
    """The ObserverTuning of the rival options given; an option for a rival the command does not
    use is ignored with a warning. Invalid values raise (with the flag's name, via
    :func:`_as_typed`)."""
    from omr_freq.observers.tuning import ObserverTuning

    used: dict[str, object] = {}
    for f, owner in _RIVAL_OPTIONS.items():
        value = getattr(args, f, None)
        if value is None:
            continue
        if owner not in observers:
            _warn(
                f"`--{f.replace('_', '-')}`: applies to {owner} only, and this command uses "
                f"{', '.join(observers)}; ignored"
            )
            continue
        used[f] = tuple(value) if f == "fal_alpha" else value
    return ObserverTuning(**used)  # type: ignore[arg-type]


def _tuning_record(observer: str, tuning: object) -> dict[str, object]:
    """The JSON keys of the rival option an observer's derivation is keyed by (none for the
    paper's three, so their JSON is unchanged)."""
    field = {"geso": "extended_order", "cascade": "cascade_ratio"}.get(observer)
    return {} if field is None else {field: getattr(tuning, field)}


def _refuse_not_lti(observer: str, command: str) -> None:
    """``tf``/``bode`` of tvgeso or faleso: they have no transfer function; say what does."""
    from omr_freq.errors import ParameterError

    if observer == "tvgeso":
        raise ParameterError(
            f"`{command} tvgeso`: tvgeso is time-varying (its bandwidth grows from "
            "tv_start_fraction * wo to wo), so it has no transfer function; `omr-freq tf teso` "
            "gives its limit at the final bandwidth wo"
        )
    if observer == "faleso":
        raise ParameterError(
            f"`{command} faleso`: faleso is nonlinear (fal in its corrections), so it has no "
            "transfer function; `omr-freq describe faleso` gives its describing-function view, "
            "and `omr-freq tf teso` the linear ESO it becomes with fal_alpha = 1"
        )


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``omr-freq``."""
    p = _Parser(
        prog="omr-freq",
        description="Observers of the SESO paper, computed and checked. Observer, controller and "
        "scenario names are case-insensitive; a value-taking option is given at most once.",
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    c = sub.add_parser("claims", help="evaluate the paper's claims ledger (or another study's)")
    c.add_argument(
        "--study",
        default="ren2020",
        type=str.lower,
        choices=_STUDIES,
        help="whose claims: the paper's (ren2020, default), the rivals' literature (rivals: "
        "about 20 s) or the two-link arm's (arm)",
    )
    c.add_argument("--json", action="store_true", help="print the ledger as JSON")
    c.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    c.add_argument(
        "--frequency-only",
        action="store_true",
        help="only the frequency-domain claims (seconds; the others simulate for about a minute)",
    )
    _add_knobs(c)  # every claim evaluated for that robot, wo and LPD gains

    t = sub.add_parser("tf", help="print an observer's derived transfer functions")
    t.add_argument("observer", type=_name(ALL_OBSERVERS), choices=ALL_OBSERVERS)
    t.add_argument(
        "--wo",
        type=_wo,
        default=None,
        help="substitute this observer bandwidth in rad/s (default: keep wo symbolic)",
    )
    fmt = t.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print as JSON")
    fmt.add_argument("--latex", action="store_true", help="print LaTeX")
    _add_tf_pid(t)
    _add_rival_options(t, _LINEAR_RIVAL_OPTIONS)
    t.add_argument(
        "--quiet", action="store_true", help="no progress line on stderr (a terminal only)"
    )

    b = sub.add_parser("bode", help="draw the Bode comparison of Fig. 5")
    b.add_argument("--wo", type=_wo, default=5.0, help="observer bandwidth in rad/s (default 5)")
    b.add_argument(
        "--out",
        type=Path,
        default=Path("bode.png"),
        help="output file; format from the suffix: .png, .svg or .pdf",
    )
    b.add_argument("--robot", type=Path, default=None, metavar="FILE",
                   help="robot file (its inertias set the noise responses; its [observer] wo "
                   "is used unless --wo is given)")  # fmt: skip
    b.add_argument(
        "--observer",
        action="append",
        default=None,
        help="draw only these observers (repeatable or a comma list; the linear ones: teso, "
        "reso, seso, geso, cascade); default the paper's three",
    )
    _add_rival_options(b, _LINEAR_RIVAL_OPTIONS)
    _add_quiet(b)

    _add_simulate(sub)
    _add_loop_commands(sub)
    _add_describe_command(sub)
    _add_rivals_command(sub)

    _add_montecarlo_command(sub)

    r = sub.add_parser("report", help="build the PDF report")
    r.add_argument("--out", type=Path, default=Path("reports/omr_freq_report.pdf"))
    _add_knobs(r)  # the ledger and the analyses evaluated for that robot, wo and LPD gains
    return p


def _add_montecarlo_command(sub: argparse._SubParsersAction) -> None:
    mc = sub.add_parser("montecarlo", help="robustness campaign: randomized plant, every pair")
    mc.add_argument("scenario", help="a scenario name (circle and square are the trajectories)")
    mc.add_argument("--runs", type=int, required=True, help="number of random draws")
    mc.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    mc.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="worker processes (default: the machine's cores, os.cpu_count(); 1 = serial)",
    )
    mc.add_argument(
        "--uncertainty",
        type=float,
        default=0.2,
        help="relative half-width of the uniform spread of m, Iv and p1 (default 0.2)",
    )
    mc.add_argument(
        "--accuracy",
        type=int,
        default=0,
        metavar="N",
        help="re-run the first N draws of every pair against a DOP853 rtol 1e-10 reference and "
        "report the largest |q| error (x, y in m, theta in rad; default 0: skip)",
    )
    mc.add_argument("--json", action="store_true", help="print the summary as JSON")
    mc.add_argument(
        "--out", type=Path, default=None, help="write every run (.csv) or the whole result (.json)"
    )
    mc.add_argument(
        "--checkpoint",
        type=Path,
        default=None,
        metavar="FILE",
        help="keep every completed chunk of runs in FILE; the same command with the same FILE "
        "resumes an interrupted campaign (same numbers); a FILE of another campaign is refused",
    )
    mc.add_argument(
        "--retries",
        type=int,
        default=None,
        help="attempts after the first for a chunk lost with its worker or failing (default 3)",
    )
    mc.add_argument("--quiet", action="store_true", help="no progress bar or notes on stderr")
    mc.add_argument(
        "--observer",
        action="append",
        default=None,
        metavar="NAMES",
        help="run only these observers (repeatable or a comma list; default all)",
    )
    mc.add_argument(
        "--controller",
        action="append",
        default=None,
        metavar="NAMES",
        help="run only these controllers (repeatable or a comma list; default both)",
    )
    _add_knobs(mc)
    _add_realism(mc, "run unstable sampled loops anyway")


def _claims_config(
    args: argparse.Namespace, ids: Sequence[str], design: object, knobs: dict[str, object]
) -> dict[str, object]:
    """``claims --json``'s ``"config"``: the design every claim was evaluated for (robot values,
    which came from the robot file, wo, gains), the scenarios as run with it, and the toolkit's
    version; ``knobs``: the record of --robot, --wo, --kp, --kd (:func:`_knob_record`)."""
    from dataclasses import asdict

    from omr_freq import __version__
    from omr_freq.studies.ren2020.claims import FREQUENCY_CLAIM_IDS
    from omr_freq.studies.ren2020.scenarios import SCENARIOS

    runs = {name: design.apply(sc) for name, sc in SCENARIOS.items()}  # type: ignore[attr-defined]
    scenarios = {
        name: {
            "wo": sc.wo,
            "duration": sc.duration,
            "lpd": asdict(sc.lpd),
            "default_observer": sc.default_observer,
            "default_controller": sc.default_controller,
            "dt_output": sc.dt_output,
        }
        for name, sc in runs.items()
    }
    out = {
        "command": "claims",
        "frequency_only": bool(getattr(args, "frequency_only", False)),
        "study": getattr(args, "study", "ren2020"),
        "wo": design.wo,  # type: ignore[attr-defined]
        "wo_applies_to": list(ids),
        "time_domain_claims": [i for i in ids if i not in FREQUENCY_CLAIM_IDS],
        "time_domain_wo": sorted({sc.wo for sc in runs.values()}),
        "time_domain_note": "every claim, frequency and time domain, is evaluated for the design "
        '(the robot, wo and LPD gains under "design"): the time-domain, noise, loop and '
        "realistic-robot claims run the paper's scenarios with it applied (and the settings each "
        "claim states in its threshold)",
        "scenarios": scenarios,
        "integrator": {  # the defaults of run_scenario and of run_config, which the claims use
            "continuous": {"method": "DOP853", "rtol": 1e-9, "atol": 1e-10},
            "sampled": {"method": "DOP853", "rtol": 1e-9, "atol": 1e-12},
        },
        "design": design.to_dict(),  # type: ignore[attr-defined]
        "version": __version__,
    }
    return out | knobs | _arm_study_config(args)


def _arm_study_config(args: argparse.Namespace) -> dict[str, object]:
    """For ``--study arm``: the arm's own scenarios and design replace the paper's."""
    if getattr(args, "study", "ren2020") != "arm":
        return {}
    from dataclasses import asdict

    from omr_freq.studies.arm.scenarios import ARM_SCENARIO_NAMES, arm_scenario

    scenarios = {n: {"wo": arm_scenario(n).wo, "wc": arm_scenario(n).wc,
                     "duration": arm_scenario(n).duration, "arm": asdict(arm_scenario(n).arm)}
                 for n in ARM_SCENARIO_NAMES}  # fmt: skip
    wos = sorted({s["wo"] for s in scenarios.values()})
    return {
        "scenarios": scenarios, "wo": wos[0] if len(wos) == 1 else wos, "time_domain_wo": wos,
        "time_domain_note": "the arm's ledger runs the arm's scenarios (their wo and LPD "
        "kp = wc^2, kd = 2 wc); the paper's design does not apply",
    }  # fmt: skip


def _design(args: argparse.Namespace) -> tuple[object, dict[str, object]]:
    """The :class:`~omr_freq.studies.ren2020.design.RobotDesign` of ``claims`` and ``report``:
    ``--robot`` (read once), ``--wo``, ``--kp``, ``--kd``, the command line winning over the
    file; and the JSON config's record of them. A bad value's message names the flag or the
    file's key."""
    from omr_freq.errors import ParameterError
    from omr_freq.params import RobotParams
    from omr_freq.studies.ren2020.design import RobotDesign
    from omr_freq.studies.ren2020.scenarios import scenario

    rf = _load_robot(args.robot)
    for key in ("kp", "kd"):  # the command line's gains, checked before anything is said
        if getattr(args, key) is not None:
            try:
                RobotDesign(**{key: getattr(args, key)})
            except ParameterError as exc:
                raise ParameterError(str(exc).replace(f"`{key}`", f"`--{key}`")) from None
    # The knobs' values and sources as simulate and montecarlo read them (the ledger runs both
    # controllers: --kp/--kd set the LPD's gains, the NPD keeps its own, as they say).
    _, used = _knobbed(args, scenario("circle"), ("lpd", "npd"), rf)
    values = {k: v["value"] for k, v in used.items()}  # type: ignore[index]
    try:
        design = RobotDesign(
            robot=RobotParams() if rf is None else rf.robot,  # type: ignore[attr-defined]
            source="" if rf is None else rf.path,  # type: ignore[attr-defined]
            from_file=() if rf is None else rf.from_file,  # type: ignore[attr-defined]
            **values,
        )
    except ParameterError as exc:
        msg = str(exc)
        for key, v in used.items():
            where = "--" + key if v["source"] == "command line" else None  # type: ignore[index]
            if where is None:
                table = "observer" if key == "wo" else "controller"
                msg = msg.replace(f"`{key}`", f"robot file {rf.path!r}: `[{table}] {key}`")  # type: ignore[attr-defined]
            else:
                msg = msg.replace(f"`{key}`", f"`{where}`")
        raise ParameterError(msg) from None
    if rf is not None and rf.controller is not None and not getattr(args, "quiet", False):  # type: ignore[attr-defined]
        _note(
            f"the robot file's [controller] kind = {rf.controller!r} applies to `simulate`; the "  # type: ignore[attr-defined]
            "ledger compares the LPD and the NPD as the paper does"
        )
    return design, _knob_record(used, rf)


@contextlib.contextmanager
def _claim_progress(total: int, show: bool) -> Iterator[Callable[[str], None]]:
    """A tqdm bar on stderr over the ledger (the time-domain claims simulate for about half a
    minute), naming the claim being evaluated; a no-op when not shown."""
    if not show:
        yield lambda claim_id: None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, desc="claims", unit="claim", file=sys.stderr, leave=False)

    def step(claim_id: str) -> None:
        bar.update(0 if bar.postfix is None else 1)  # the previous claim is done
        bar.set_postfix_str(claim_id)

    try:
        yield step
    finally:
        bar.close()


#: The studies whose ledgers ``claims --study`` evaluates.
_STUDIES = ("ren2020", "rivals", "arm")


def _study_claims(args: argparse.Namespace, design: object) -> list[object]:
    """The ledger of ``--study`` for the design (the arm's runs its own scenarios' design)."""
    from omr_freq.errors import ParameterError

    if args.study != "ren2020" and args.frequency_only:
        _warn(f"`--frequency-only` selects the paper's frequency-domain claims; ignored for "
              f"--study {args.study}")  # fmt: skip
    if args.study == "rivals":
        from omr_freq.studies.rivals.claims import RIVAL_CLAIM_IDS, evaluate_rival_claims

        show = sys.stderr.isatty() and not args.quiet
        with _claim_progress(len(RIVAL_CLAIM_IDS), show=show) as step:
            return evaluate_rival_claims(design=design, progress=step)  # type: ignore[arg-type]
    if args.study == "arm":
        if not design.is_paper:  # type: ignore[attr-defined]
            raise ParameterError(
                "`--study arm` evaluates the arm's ledger on its own scenarios (arm-step, "
                "arm-track: wo = 40 rad/s, kp = 25, kd = 10); `--robot`, `--wo`, `--kp`, `--kd` "
                "apply to the paper's study and the rivals: drop them"
            )
        from omr_freq.studies.arm.claims import arm_claims

        return list(arm_claims())
    from omr_freq.studies.ren2020.claims import CLAIM_IDS, FREQUENCY_CLAIM_IDS, evaluate_claims

    every = not args.frequency_only
    total = len(CLAIM_IDS if every else FREQUENCY_CLAIM_IDS)
    with _claim_progress(total, show=sys.stderr.isatty() and not args.quiet) as step:
        return evaluate_claims(time_domain=every, progress=step, design=design)  # type: ignore[arg-type]


def _cmd_claims(args: argparse.Namespace) -> int:
    design, knobs = _design(args)
    claims = _study_claims(args, design)
    if args.json:
        out = {"claims": [c.to_dict() for c in claims]}
        out["units"] = {c.id: dict(c.units) for c in claims}  # type: ignore[assignment]
        ids = [c.id for c in claims]
        out["config"] = _claims_config(args, ids, design, knobs)  # type: ignore[assignment]
        print(json.dumps(out, indent=2))
        return 0
    if not design.is_paper:  # type: ignore[attr-defined]
        print(design.heading())  # type: ignore[attr-defined]
    width = max(len(c.id) for c in claims)
    for c in claims:
        print(f"{c.id:<{width}}  {c.verdict:<6}  {c.explanation}")
    return 0


def _cmd_tf(args: argparse.Namespace) -> int:
    import sympy as sp

    from omr_freq.errors import ParameterError
    from omr_freq.symbolic.derivation import (
        SYMBOLS,
        derive_for,
        measures_position,
        monic_form,
        to_latex,
    )

    _say_tf(args)
    _refuse_not_lti(args.observer, "tf")
    tuning = _tuning(args, (args.observer,))
    if args.pid:
        if args.observer in RIVALS:
            raise ParameterError(
                f"`--pid` is derived for the paper's observers (teso, reso, seso), got "
                f"{args.observer!r}; drop `--pid` to print its transfer functions"
            )
        return _cmd_tf_pid(args)
    _say_deriving(args, tuning)
    d = derive_for(args.observer, tuning)
    exprs = {
        "disturbance_tf": d.disturbance_tf_wo,
        "measurement_tf": d.measurement_tf_wo,
        "input_tf": d.input_tf_wo,
        "char_poly": d.char_poly_wo,
        "disturbance_tf_general_gains": d.disturbance_tf,
    }
    if args.wo is not None:
        wo = sp.nsimplify(args.wo)  # exact, so 5 prints as 125/(s + 5)**3
        var = {"char_poly": SYMBOLS["lambda"]}
        exprs = {
            k: monic_form(v.subs(SYMBOLS["wo"], wo), var.get(k, SYMBOLS["s"]))
            for k, v in exprs.items()
        }
        # 2.5 rather than 5/2: the numbers as the user typed them
        exprs = {
            k: v.xreplace({a: sp.Float(a) for a in v.atoms(sp.Rational) if not a.is_integer})
            for k, v in exprs.items()
        }
    if args.json:
        out = {"observer": args.observer, "wo": args.wo}
        out |= _tuning_record(args.observer, tuning)
        out |= {k: sp.sstr(v, full_prec=False) for k, v in exprs.items()}
        out["disturbance_tf_latex"] = to_latex(exprs["disturbance_tf"])
        out["units"] = {
            "wo": "rad/s", "disturbance_tf": "N/N (F -> F^)", "input_tf": "N/N (tau -> F^)",
            "measurement_tf": "N/m (q -> F^)" if measures_position(args.observer)
            else "N s/m (q' -> F^)", "char_poly": "polynomial in lambda (1/s)",
        }  # fmt: skip
        out["config"] = {
            "command": "tf", "observer": args.observer, "wo": args.wo,
            **_tuning_record(args.observer, tuning), "version": __version__,
        }  # fmt: skip
        print(json.dumps(out, indent=2))
    elif args.latex:
        for k, v in exprs.items():
            print(f"% {k}\n{to_latex(v)}")
    else:
        for k, v in exprs.items():
            print(f"{k}: {sp.sstr(v, full_prec=False)}")
    return 0


def _add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--quiet", action="store_true", help="no progress line on stderr (a terminal only)"
    )


def _say_stage(args: argparse.Namespace, message: str) -> None:
    """On a terminal and without ``--quiet``: ``[command] message`` on stderr, before work that
    takes seconds (the paper's derivations, a sweep, drawing)."""
    if not args.quiet and sys.stderr.isatty():
        print(f"[{args.command}] {message}", file=sys.stderr, flush=True)


def _say_deriving(args: argparse.Namespace, tuning: object) -> None:
    """On a terminal and without ``--quiet``, a line on stderr before a derivation that takes
    noticeably long: the rivals' (geso with m = 4, the cascade: general gains of 5 or 6 states,
    about half a second, seconds on a loaded machine); the paper's three take about 0.1 s."""
    if args.quiet or not sys.stderr.isatty() or args.observer not in ("geso", "cascade"):
        return
    if args.observer == "geso":
        what = f"m = {tuning.extended_order}"  # type: ignore[attr-defined]
    else:
        what = f"ratio = {tuning.cascade_ratio:g}"  # type: ignore[attr-defined]
    print(f"[tf] deriving {args.observer.upper()} ({what}) ...", file=sys.stderr, flush=True)


def _say_tf(args: argparse.Namespace) -> None:
    """On stderr: the ``tf`` options that cannot affect what is printed, and why."""
    pid_only = [f"`--{d}`" for d in ("kp", "kd", "channel", "robot") if _given(args, d)]
    if pid_only and not args.pid:
        _warn(f"{', '.join(pid_only)}: no effect without `--pid` (the PID's numbers); ignored")
    elif pid_only and args.wo is None:
        _warn(f"{', '.join(pid_only)}: no effect without `--wo` (--pid prints symbols); ignored")
    if args.pid and args.latex:
        _warn("`--latex` has no effect with `--pid` (plain text or --json); ignored")


def _cmd_bode(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from omr_freq import figures
    from omr_freq.analysis.frequency import compare
    from omr_freq.io import check_writable

    check_writable(args.out, "--out", figures.FIGURE_SUFFIXES)  # fail before computing
    rf = _load_robot(args.robot)
    wo = args.wo
    if rf is not None and rf.wo is not None and not _given(args, "wo"):
        wo = rf.wo
    params = None if rf is None else rf.robot
    observers = OBSERVERS
    if args.observer is not None:
        observers = _pair_filter(args.observer, ALL_OBSERVERS, "--observer")
        for name in observers:
            _refuse_not_lti(name, "bode")
    tuning = _tuning(args, observers)
    _say_stage(args, f"deriving {', '.join(observers)} and drawing their Bode plots ...")
    fig = figures.bode_comparison(compare(wo, params=params, observers=observers, tuning=tuning))
    path = figures.save(fig, args.out, "--out")
    print(f"wrote {path}")
    return 0


def _human(v: object) -> str:
    """A metric for people: 4 significant digits (None, a run that never settled: "never")."""
    return "never" if v is None else f"{v:.4g}" if isinstance(v, float) else str(v)


def _json_number(v: float) -> float | None:
    # JSON has no infinity: a quantity that never settled in the record is null.
    return v if math.isfinite(v) else None


_REAL_FLAGS = ("ts", "design", "delay", "noise_mm", "cutoff", "friction", "saturation", "mismatch")


def _sampled_asked(args: argparse.Namespace) -> bool:
    """Whether the "robot as built" options ask for the sampled-data loop."""
    return args.realistic or any(getattr(args, k) is not None for k in _REAL_FLAGS)


def _real_config(args: argparse.Namespace, robot: bool) -> object:
    """The :class:`~omr_freq.sensitivity.RealConfig` the "robot as built" options describe
    (preset, then each override)."""
    from dataclasses import replace

    from omr_freq.models.actuation import ModelMismatch, WheelFriction
    from omr_freq.studies.ren2020.sensitivity import IDEAL, REALISTIC

    cfg = REALISTIC if args.realistic else IDEAL
    if args.ts is not None:
        cfg = replace(cfg, Ts=args.ts)
    if args.design is not None:
        cfg = replace(cfg, design=args.design)
    if args.delay is not None:
        cfg = cfg.with_value("delay_samples", args.delay)
    if args.noise_mm is not None:
        cfg = cfg.with_value("sigma_xy_mm", args.noise_mm)
    if args.cutoff is not None:
        sensors = replace(cfg.sensors, velocity="filtered", cutoff_rad_s=args.cutoff)
        cfg = replace(cfg, sensors=sensors)
    if args.friction is not None:
        viscous = 2.0 if args.friction > 0 else 0.0
        cfg = replace(cfg, friction=WheelFriction(coulomb_n=args.friction, viscous_n_s_m=viscous))
    if args.saturation is not None:
        cfg = replace(cfg, u_limit_v=args.saturation or None)
    if args.mismatch is not None:
        m = args.mismatch
        cfg = replace(cfg, mismatch=ModelMismatch(rel_m=m, rel_Iv=m, rel_p1=m))
    if not robot:  # a single channel has no wheels
        cfg = replace(cfg, friction=WheelFriction(), u_limit_v=None)
    return cfg


def _say_realism(args: argparse.Namespace, robot: bool, cfg: object | None) -> None:
    """On stderr: the "robot as built" options that cannot affect the run (a warning each) and
    the implicit switch to the sampled-data loop (one note; none with ``--ts``)."""
    if not robot:
        for dest, what in (("friction", "wheel friction"), ("saturation", "voltage limit")):
            if getattr(args, dest) is not None:
                _warn(
                    f"`--{dest}` has no effect on {args.scenario!r}: a single-channel scenario "
                    f"has no wheels, so no {what} is applied"
                )
    if cfg is None:
        knobs = (args.robot, getattr(args, "wo", None), getattr(args, "kp", None),
                 getattr(args, "kd", None))  # fmt: skip
        if args.allow_unstable and all(k is None for k in knobs):
            _warn(
                "`--allow-unstable` has no effect: it concerns the sampled-data loop and a "
                "user's robot or gains (`--robot`, `--wo`, `--kp`, `--kd`), and none is given "
                "(the paper's continuous loop runs)"
            )
        return
    if args.ts is None and not getattr(args, "quiet", False):
        flags = ["--realistic"] if args.realistic else []
        flags += [f"--{k.replace('_', '-')}" for k in _REAL_FLAGS if getattr(args, k) is not None]
        verb = "switches" if len(flags) == 1 else "switch"
        _note(
            f"{', '.join(flags)} {verb} to the sampled-data loop: Ts = {cfg.Ts:g} s, "  # type: ignore[attr-defined]
            f"{cfg.design} observer design, zero-order hold on u (`--ts` sets the sample time)"  # type: ignore[attr-defined]
        )


def _noisy(cfg: object) -> bool:
    """Whether a :class:`RealConfig` draws sensor noise (from its seed)."""
    s = cfg.sensors  # type: ignore[attr-defined]
    return any((s.sigma_xy_mm, s.sigma_theta_mrad, s.sigma_v_mm_s, s.sigma_omega_mrad_s))


def _say_simulate(args: argparse.Namespace, sc: object, cfg: object | None) -> None:
    """On stderr: the ``simulate`` options that cannot affect this run, and why."""
    from omr_freq.studies.ren2020.scenarios import SCENARIO_NAMES, scenario

    _say_realism(args, sc.model == "robot", cfg)  # type: ignore[attr-defined]
    if _given(args, "seed") and not sc.seeded and not (cfg is not None and _noisy(cfg)):  # type: ignore[attr-defined]
        seeded = ", ".join(repr(n) for n in SCENARIO_NAMES if scenario(n).seeded)
        noise = " and this run draws no sensor noise" if cfg is not None else ""
        _warn(
            f"`--seed` {args.seed} has no effect: the {args.scenario!r} scenario has no random "
            f"disturbance (the seeded ones: {seeded}){noise}; it is ignored"
        )
    if cfg is not None and _given(args, "backend"):
        _warn(
            f"`--backend` {args.backend} has no effect: the sampled-data loop runs on its own "
            "compiled stepper; it is ignored"
        )


def _run_real(
    args: argparse.Namespace, cfg: object, sc: object | None = None, observer: object = None
) -> object:
    """The sampled-data run the ``simulate`` options describe (``cfg``: :func:`_real_config`;
    ``sc``: the scenario with the knobs applied, None for the paper's; ``observer``: a rival's
    Observer, None for the name on the command line)."""
    from dataclasses import replace

    from omr_freq.errors import UnstableLoopError
    from omr_freq.studies.ren2020.sensitivity import run_config

    if args.seed is not None:
        cfg = replace(cfg, seed=args.seed)  # type: ignore[type-var]
    try:
        return run_config(
            args.scenario if sc is None else sc,  # type: ignore[arg-type]
            args.observer if observer is None else observer, args.controller, cfg,
            allow_unstable=args.allow_unstable,
        )  # fmt: skip
    except UnstableLoopError as exc:
        raise UnstableLoopError(
            f"{exc} (on the command line: `--ts`, `--allow-unstable`)",
            exc.Ts, exc.wo, exc.spectral_radius, exc.largest_stable_Ts,
        ) from None  # fmt: skip


def _realism(cfg: object) -> dict[str, object]:
    """The "robot as built" settings of a :class:`RealConfig` by the flag that sets each (what
    ``--ts``, ``--design``, ... would be given to repeat the run), and in full."""
    from omr_freq.sim.result import json_ready

    s, f, mm = cfg.sensors, cfg.friction, cfg.mismatch  # type: ignore[attr-defined]
    coulomb = f.coulomb_n if isinstance(f.coulomb_n, int | float) else max(f.coulomb_n)
    return {
        "ts": cfg.Ts,  # type: ignore[attr-defined]
        "design": cfg.design,  # type: ignore[attr-defined]
        "delay": cfg.delay_samples,  # type: ignore[attr-defined]
        "noise_mm": s.sigma_xy_mm,
        "cutoff": s.cutoff_rad_s if s.velocity == "filtered" else None,
        "friction": float(coulomb),
        "saturation": cfg.u_limit_v or 0.0,  # type: ignore[attr-defined]
        "mismatch": mm.rel_m,
        "seed": cfg.seed,  # type: ignore[attr-defined]
        "sensors": json_ready(s),
        "wheel_friction": json_ready(f),
        "model_mismatch": json_ready(mm),
    }


def _knobbed(
    args: argparse.Namespace, sc: object, controllers: Sequence[str], rf: object | None
) -> tuple[object, dict[str, object]]:
    """The scenario ``sc`` with ``--robot``, ``--wo``, ``--kp``, ``--kd`` (and ``simulate``'s
    ``--duration``) applied, the command line winning over the robot file; ``sc`` itself when
    none is given (today's run exactly). ``rf``: the RobotFile of ``--robot`` (None without).
    Returns the scenario and the values used with their source. ``controllers``: the
    controllers the run uses, to refuse ``--kp``/``--kd`` where they cannot apply (the NPD's
    gains follow from its wc, Eq. 10)."""
    from dataclasses import replace

    from omr_freq.controllers.pd import LPD
    from omr_freq.errors import ParameterError

    changes: dict[str, object] = {}
    used: dict[str, object] = {}
    if rf is not None:
        changes["robot"] = rf.robot  # type: ignore[attr-defined]
    for key in ("wo", "kp", "kd"):
        cli = getattr(args, key)
        filed = getattr(rf, key) if rf is not None else None
        value = cli if cli is not None else filed
        if value is not None:
            used[key] = {"value": value, "source": "command line" if cli is not None else
                         "robot file"}  # fmt: skip
    if "wo" in used:
        changes["wo"] = used["wo"]["value"]  # type: ignore[index]
    gains = [k for k in ("kp", "kd") if k in used]
    if gains:
        cli_gains = [f"`--{k}`" for k in gains if _set_here(args, k)]
        if "lpd" not in controllers:
            what = ", ".join(cli_gains) or f"the robot file's [controller] {', '.join(gains)}"
            msg = (
                f"{what}: the LPD's gains, and this run uses the NPD only (its gains follow "
                "from its bandwidth wc, Eq. 10)"
            )
            if cli_gains:
                raise ParameterError(f"{msg}; give `--controller lpd` or leave them out")
            _warn(f"{msg}; ignored")
        elif "npd" in controllers and not getattr(args, "quiet", False):
            _note(f"{', '.join(gains)} set the LPD's gains; the NPD pairs keep theirs (Eq. 10)")
        lpd = sc.lpd  # type: ignore[attr-defined]
        kp = used["kp"]["value"] if "kp" in used else lpd.Kp  # type: ignore[index]
        kd = used["kd"]["value"] if "kd" in used else lpd.Kd  # type: ignore[index]
        changes["lpd"] = LPD(kp, kd)
    duration = getattr(args, "duration", None)
    if duration is not None:
        limit = sc.duration  # type: ignore[attr-defined]
        if not math.isfinite(duration) or not 0 < duration <= limit:
            raise ParameterError(
                f"`--duration` must be in (0, {limit:g}] s for {sc.name!r} (its reference and "  # type: ignore[attr-defined]
                f"disturbance are defined up to {limit:g} s), got {duration!r}"
            )
        changes["duration"] = float(duration)
        used["duration"] = {"value": float(duration), "source": "command line"}
    return (replace(sc, **changes) if changes else sc), used  # type: ignore[type-var]


def _set_here(args: argparse.Namespace, dest: str) -> bool:
    """Whether ``--dest`` was given (not a default)."""
    return getattr(args, dest, None) is not None


def _simulate_config(
    args: argparse.Namespace, sc: object, res: object, cfg: object | None, knobs: dict
) -> dict:
    """``simulate --json``'s ``"config"``: the command, the scenario, the run's own record
    (:attr:`SimulationResult.config`), the seed in effect and the realism settings."""
    from dataclasses import replace

    seed = None
    if cfg is not None:
        seed = args.seed if args.seed is not None else cfg.seed  # type: ignore[attr-defined]
        cfg = replace(cfg, seed=seed)  # type: ignore[type-var]
    elif sc.seeded:  # type: ignore[attr-defined]
        seed = args.seed if args.seed is not None else sc.disturbance.seed  # type: ignore[attr-defined]
    out: dict[str, object] = {"command": "simulate", "scenario": args.scenario}
    out |= res.config  # type: ignore[attr-defined]
    out |= {
        "backend": args.backend if cfg is None else res.backend,  # type: ignore[attr-defined]
        "seed": seed,
        "sampled": cfg is not None,
        "realistic": bool(args.realistic),
        "allow_unstable": bool(args.allow_unstable),
        "realism": None if cfg is None else _realism(cfg),
    }
    return out | knobs


def _knob_record(used: dict[str, object], rf: object | None) -> dict[str, object]:
    """The JSON ``config``'s record of the knobs: nothing when none is given (today's JSON);
    else ``"knobs"`` (each value used and its source) and, with a file, ``"robot_file"``."""
    out: dict[str, object] = {}
    if used:
        out["knobs"] = used
    if rf is not None:
        out["robot_file"] = rf.to_dict()  # type: ignore[attr-defined]
    return out


def _simulate_tuning(
    args: argparse.Namespace, sc: object, sampled: bool, used: dict[str, object]
) -> tuple[str, object]:
    """``simulate``'s observer and its ObserverTuning. A rival's parameters go to the knobs'
    record."""
    name = args.observer or sc.default_observer  # type: ignore[attr-defined]
    tuning = _tuning(args, (name,))
    mine = [f for f, owner in _RIVAL_OPTIONS.items() if owner == name]
    if mine:  # a rival's run records its parameters, given or default
        given = any(getattr(args, f, None) is not None for f in mine)
        used["tuning"] = {
            "value": {f: getattr(tuning, f) for f in mine},
            "source": "command line" if given else "default",
        }
    return name, tuning


def _arm_scenario_and_file(args: argparse.Namespace) -> tuple[object, object]:
    """The arm scenario ``args.scenario`` and the robot file of ``--robot`` (None without), an
    OMR file (a ``[robot]`` table) refused for the arm."""
    from omr_freq.errors import ParameterError
    from omr_freq.robotfile import ArmFile
    from omr_freq.studies.arm.scenarios import arm_scenario

    sc = arm_scenario(args.scenario)
    rf = _load_robot(args.robot)
    if rf is not None and not isinstance(rf, ArmFile):
        raise ParameterError(
            f"{args.scenario!r} simulates the two-link arm, but robot file {str(args.robot)!r} "
            "describes the omnidirectional robot ([robot]); give a file with an [arm] table"
        )
    return sc, rf


def _check_user_loop(args: argparse.Namespace, sc: object, obs: object) -> None:
    """A user's robot or gains (``--robot``, ``--wo``, ``--kp``, ``--kd``) on the continuous
    loop: each channel's loop, linearized at rest (the nominal robot, the PD's gains at e = 0),
    is checked before anything runs; an unstable one is refused with its stability abscissa
    unless ``--allow-unstable``. Observers without a margins model (geso, cascade) are run
    unchecked (a diverging run is still stopped and reported)."""
    import numpy as np

    from omr_freq.analysis.margins import loop_margins
    from omr_freq.controllers.pd import make_controller
    from omr_freq.errors import ParameterError
    from omr_freq.observers.tuning import linear_base

    base = linear_base(obs.name)  # type: ignore[attr-defined]
    if base not in OBSERVERS or args.allow_unstable:
        return
    ctrl = make_controller(args.controller or sc.default_controller, lpd_default=sc.lpd)  # type: ignore[attr-defined]
    n = len(obs.channels)  # type: ignore[attr-defined]
    kp, kd = (np.broadcast_to(np.asarray(g, dtype=float), (n,))
              for g in ctrl.gains(np.zeros(n), np.zeros(n)))  # fmt: skip
    for j, ch in enumerate(obs.channels):  # type: ignore[attr-defined]
        lm = loop_margins(base, obs.wo, float(kp[j]), float(kd[j]), params=obs.params,  # type: ignore[attr-defined]
                          channel=ch)  # fmt: skip
        if not lm.stable:
            raise ParameterError(
                f"refusing to run: the continuous loop of channel {ch} is unstable for this "
                f"robot and design ({obs.name.upper()} at wo = {obs.wo:g} rad/s, kp = "  # type: ignore[attr-defined]
                f"{kp[j]:g}, kd = {kd[j]:g} at e = 0; linearized at rest, closed-loop stability "
                f"abscissa {lm.stability_abscissa:+.4g} 1/s > 0); change `--wo`, `--kp`, `--kd` "
                "or the robot file, or pass `--allow-unstable` to run it anyway"
            )


def _cmd_simulate(args: argparse.Namespace) -> int:
    from omr_freq.analysis import metrics
    from omr_freq.errors import check_choice
    from omr_freq.studies.arm.scenarios import ARM_SCENARIO_NAMES
    from omr_freq.studies.ren2020.scenarios import SCENARIO_NAMES, run_scenario, scenario

    if _canonical(args.scenario, ARM_SCENARIO_NAMES) in ARM_SCENARIO_NAMES:
        return _cmd_simulate_arm(args)
    args.scenario = _canonical(args.scenario, SCENARIO_NAMES)
    check_choice("scenario", args.scenario, SCENARIO_NAMES)
    _check_outputs(args)
    sc = scenario(args.scenario)
    robot = sc.model == "robot"
    sampled = _sampled_asked(args)
    cfg = _real_config(args, robot) if sampled else None  # checked before anything is said
    rf = _load_robot(args.robot)
    file_kind = None if rf is None else rf.controller  # type: ignore[attr-defined]
    if args.controller is None and file_kind is not None:
        args.controller = file_kind  # the file's [controller] kind, below the command line
    used_ctrl = args.controller or sc.default_controller
    mine, used = _knobbed(args, sc, (used_ctrl,), rf)
    if file_kind is not None:
        used["controller"] = {"value": file_kind, "source": "robot file"}
    used_obs, tuning = _simulate_tuning(args, sc, sampled, used)
    rival = used_obs in RIVALS
    _say_simulate(args, sc, cfg)
    if sampled:
        obs = mine.observer(used_obs, tuning=tuning) if rival else None  # type: ignore[attr-defined]
        res = _run_real(args, cfg, None if mine is sc else mine, obs)
        m = res.tracking_indices()
        if not robot:
            m |= res.estimation_indices(sc.channel)
    elif mine is not sc or rival:
        from omr_freq.studies.ren2020.scenarios import run

        obs = mine.observer(used_obs, tuning=tuning)  # type: ignore[attr-defined]
        if mine is not sc:
            _check_user_loop(args, mine, obs)
        res = run(mine, obs, args.controller, seed=args.seed, backend=args.backend)
        m = metrics.tracking_indices(res)
        if not robot:
            m |= metrics.estimation_indices(res, sc.channel)
    else:
        res = run_scenario(
            args.scenario, args.observer, args.controller, args.seed, backend=args.backend
        )
        m = metrics.tracking_indices(res)
        if not robot:
            m |= metrics.estimation_indices(res, sc.channel)
    if robot:
        keys: tuple[str, ...] = ("iae_xy", "iae_theta", "mae_xy", "mae_theta", "peak_voltage")
        if sampled:
            m["saturation_fraction"] = float(max(res.saturation_fraction))
            keys += ("saturation_fraction",)
    else:
        keys = ("max_abs_estimation_error", "time_of_max", "settling_time",
                "rms_estimation_error", f"iae_{sc.channel}", f"mae_{sc.channel}")  # fmt: skip
    out = {
        "scenario": args.scenario,
        "observer": res.observer.name,
        "controller": res.controller.name,
        "metrics": {k: _json_number(float(m[k])) for k in keys if k in m},
    }
    out["units"] = metrics.units_of(out["metrics"], sc.channel)  # type: ignore[arg-type]
    out["config"] = _simulate_config(args, sc, res, cfg, _knob_record(used, rf))
    if sampled:
        out["stable"] = bool(res.stable)
        out["sampled"] = {"Ts": res.Ts, "design": res.design, "delay_samples": res.delay_samples,
                          "spectral_radius": res.stability.spectral_radius}  # fmt: skip
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        from omr_freq import figures

        fig = figures.tracking_errors([res]) if robot else figures.disturbance_estimates([res])
        print(f"wrote {figures.save(fig, args.plot, '--plot')}", file=sys.stderr)
    _write_run(args, res, out)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f"{sc.title}: {out['observer']} + {out['controller']}"
            + (f" (sampled, Ts = {res.Ts:g} s, {res.design})" if sampled else "")
        )
        if sampled and not out["stable"]:
            print(
                "  WARNING: the sampled loop is unstable (spectral radius "
                f"{out['sampled']['spectral_radius']:.4g} > 1): these numbers describe a "
                "diverging loop"
            )
        for k, v in out["metrics"].items():
            print(f"  {k:26s} {_human(v)} {out['units'][k]}")
    return 0


def _check_outputs(args: argparse.Namespace) -> None:
    """``simulate --plot`` and ``--out``: writable and of a known kind, before anything runs."""
    from omr_freq.io import check_writable

    if args.plot is not None:
        from omr_freq.figures import FIGURE_SUFFIXES

        check_writable(args.plot, "--plot", FIGURE_SUFFIXES)
    if args.out is not None:
        check_writable(args.out, "--out", (".csv", ".json"))


def _write_run(args: argparse.Namespace, res: object, record: dict) -> None:
    """``simulate --out``: every signal of ``res`` on its grid, written whole or not at all (.csv:
    ``SimulationResult.to_pandas``; .json: ``record`` with ``signals`` and ``signal_units``)."""
    if args.out is None:
        return
    from omr_freq.io import atomic_path

    with atomic_path(args.out, "--out") as tmp:
        if args.out.suffix.lower() == ".csv":
            res.to_pandas().to_csv(tmp)  # type: ignore[attr-defined]
        else:
            signals = {"t": res.t.tolist()}  # type: ignore[attr-defined]
            signals |= {k: v.tolist() for k, v in res.signals().items()}  # type: ignore[attr-defined]
            payload = record | {"signals": signals, "signal_units": res.signal_units()}  # type: ignore[attr-defined]
            tmp.write_text(json.dumps(payload, allow_nan=False), encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)


def _arm_refusals(args: argparse.Namespace) -> None:
    """What ``simulate`` of an arm scenario does not take (yet), each with its reason."""
    from omr_freq.errors import ParameterError

    name = args.scenario
    if _sampled_asked(args):
        raise ParameterError(
            f"{name!r} runs the arm's continuous loop: the robot-as-built options (sampling, "
            "noise, saturation, friction, mismatch) apply to the robot's scenarios"
        )
    if args.controller is not None and args.controller not in ("lpd", "npd"):
        raise ParameterError(
            f"`--controller` {args.controller!r}: the arm's scenarios take lpd (kp = wc^2, "
            "kd = 2 wc, or --kp/--kd) or npd"
        )
    _check_outputs(args)


def _cmd_simulate_arm(args: argparse.Namespace) -> int:
    """``simulate arm-step`` / ``arm-track``: the arm's per-joint ESO loop
    (:mod:`omr_freq.studies.arm.scenarios`); ``--robot`` takes an ``[arm]`` file."""
    from dataclasses import replace

    from omr_freq.analysis import metrics
    from omr_freq.controllers.pd import LPD
    from omr_freq.errors import ParameterError
    from omr_freq.sim.solver import solve
    from omr_freq.studies.arm.scenarios import ARM_SCENARIO_NAMES, arm_loop

    args.scenario = _canonical(args.scenario, ARM_SCENARIO_NAMES)
    _arm_refusals(args)
    sc, rf = _arm_scenario_and_file(args)
    changes: dict[str, object] = {}
    if rf is not None:
        changes["arm"] = rf.arm
    wo = args.wo if args.wo is not None else (rf.wo if rf is not None else None)
    if wo is not None:
        changes["wo"] = wo
    if args.duration is not None:
        if not 0 < args.duration <= sc.duration:
            raise ParameterError(
                f"`--duration` must be in (0, {sc.duration:g}] s for {args.scenario!r}, got "
                f"{args.duration!r}"
            )
        changes["duration"] = float(args.duration)
    sc = replace(sc, **changes) if changes else sc
    kind = args.controller or (rf.controller if rf is not None else None) or "lpd"
    ctrl: object = kind
    kp = args.kp if args.kp is not None else (rf.kp if rf is not None else None)
    kd = args.kd if args.kd is not None else (rf.kd if rf is not None else None)
    if kind == "lpd" and (kp is not None or kd is not None):
        base = sc.controller("lpd")
        ctrl = LPD(base.Kp if kp is None else kp, base.Kd if kd is None else kd)
    name = args.observer or "seso"
    obs = sc.observer(name, tuning=_tuning(args, (name,)))  # a rival with its options too
    res = solve(arm_loop(sc, obs, ctrl), backend=args.backend)
    m = metrics.tracking_indices(res)
    keys = ("iae_q1", "iae_q2", "mae_q1", "mae_q2", "peak_tau_q1", "peak_tau_q2")
    out: dict[str, object] = {
        "scenario": args.scenario,
        "observer": res.observer.name,
        "controller": res.controller.name,
        "metrics": {k: _json_number(float(m[k])) for k in keys},
    }
    out["units"] = metrics.units_of(out["metrics"])  # type: ignore[arg-type]
    out["config"] = {"command": "simulate", "scenario": args.scenario} | res.config | {
        "backend": args.backend, "robot_file": None if rf is None else rf.to_dict(),
    }  # fmt: skip
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        from omr_freq import figures

        fig = figures.tracking_errors([res])
        print(f"wrote {figures.save(fig, args.plot, '--plot')}", file=sys.stderr)
    _write_run(args, res, out)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{sc.title}: {out['observer']} + {out['controller']}")
        for k, v in out["metrics"].items():  # type: ignore[attr-defined]
            print(f"  {k:26s} {_human(v)} {out['units'][k]}")  # type: ignore[index]
    return 0


def _check_montecarlo(args: argparse.Namespace) -> None:
    from omr_freq.errors import check_choice
    from omr_freq.io import check_writable
    from omr_freq.studies.ren2020.scenarios import SCENARIO_NAMES

    args.scenario = _canonical(args.scenario, SCENARIO_NAMES)
    check_choice("scenario", args.scenario, SCENARIO_NAMES)
    _check_montecarlo_numbers(args)
    if args.out is not None:
        check_writable(args.out, "--out", (".csv", ".json"))
    if args.checkpoint is not None:
        check_writable(args.checkpoint, "--checkpoint")


def _check_montecarlo_numbers(args: argparse.Namespace) -> None:
    """``montecarlo``'s counts and fractions (every scenario, the robot's and the arm's)."""
    from omr_freq.errors import ParameterError

    if args.runs <= 0:
        raise ParameterError(f"`--runs` must be a positive integer, got {args.runs}")
    if not 0 <= args.uncertainty < 1:
        raise ParameterError(
            f"`--uncertainty` must be a fraction in [0, 1), got {args.uncertainty}; e.g. 0.2"
        )
    if args.jobs is not None and args.jobs <= 0:
        raise ParameterError(f"`--jobs` must be a positive integer, got {args.jobs}")
    if args.retries is not None and args.retries < 0:
        raise ParameterError(f"`--retries` must be a non-negative integer, got {args.retries}")
    if not 0 <= args.accuracy <= args.runs:
        raise ParameterError(
            f"`--accuracy` must be a number of draws in [0, --runs = {args.runs}], got "
            f"{args.accuracy}"
        )


def _montecarlo_campaign(args: argparse.Namespace) -> tuple[object, dict[str, object]]:
    """The campaign the options describe (the paper's continuous loop, or with the "robot as
    built" options its sampled robot) and the config's record of the knobs."""
    from dataclasses import replace

    from omr_freq.studies.ren2020.robustness import campaign_for
    from omr_freq.studies.ren2020.scenarios import scenario

    sc = scenario(args.scenario)
    robot = sc.model == "robot"
    config = _real_config(args, robot) if _sampled_asked(args) else None
    observers = (  # the paper's three by default; a rival when named
        OBSERVERS
        if args.observer is None
        else _pair_filter(args.observer, ALL_OBSERVERS, "--observer")
    )
    controllers = _pair_filter(args.controller, _CONTROLLERS, "--controller")
    rf = _load_robot(args.robot)
    mine, used = _knobbed(args, sc, controllers, rf)
    if rf is not None and rf.controller is not None and not args.quiet:  # type: ignore[attr-defined]
        _note(
            f"the robot file's [controller] kind = {rf.controller!r} applies to `simulate`; "  # type: ignore[attr-defined]
            "montecarlo runs the controllers of `--controller` (default both)"
        )
    _say_realism(args, robot, config)
    if args.observer is None and args.controller is None and mine is sc:
        campaign = campaign_for(args.scenario, args.uncertainty, config)  # today's campaign
    else:
        campaign = campaign_for(
            mine, args.uncertainty, config, observers=observers, controllers=controllers
        )
    knobs = _knob_record(used, rf)
    return (replace(campaign, allow_unstable=True) if args.allow_unstable else campaign), knobs


def _pair_filter(given: Sequence[str] | None, names: Sequence[str], flag: str) -> tuple[str, ...]:
    """``--observer``/``--controller`` of ``montecarlo``: repeatable, comma lists, any case;
    the names kept in the paper's order (all of them when not given)."""
    from omr_freq.errors import ParameterError

    if given is None:
        return tuple(names)
    asked = [_canonical(n.strip(), names) for g in given for n in g.split(",") if n.strip()]
    unknown = [n for n in asked if n not in names]
    if unknown or not asked:
        raise ParameterError(
            f"`{flag}` must name one or more of {', '.join(names)} (comma-separated or "
            f"repeated), got {', '.join(map(repr, unknown or given))}"
        )
    return tuple(n for n in names if n in asked)


def _interrupted(exc: object, argv: Sequence[str], checkpoint: Path | None) -> int:
    """Say what an interrupt left and how to go on; the shell's 128 + signal."""
    import shlex
    import signal

    name = signal.Signals(exc.signum).name  # type: ignore[attr-defined]
    done = f"{exc.runs_done} of {exc.runs} runs done"  # type: ignore[attr-defined]
    if checkpoint is not None:
        again = shlex.join(["omr-freq", *argv])
        msg = f"{done}, kept in {checkpoint}; resume with:\n  {again}"
    else:
        msg = f"{done} and not kept (no --checkpoint); add --checkpoint FILE to keep them"
    print(f"omr-freq: interrupted by {name}: {msg}", file=sys.stderr)
    return exc.exit_code  # type: ignore[attr-defined]


def _say_resume(args: argparse.Namespace, campaign: object) -> None:
    """On stderr: how many runs a checkpoint of this campaign already holds."""
    from omr_freq.campaigns import montecarlo
    from omr_freq.campaigns.checkpoint import differences, read_checkpoint

    stored, records, _ = read_checkpoint(args.checkpoint)
    if differences(stored, montecarlo.identity(campaign, args.seed)):
        return  # run() refuses it, naming what differs
    kept = sum(min(m["stop"], args.runs) - m["start"] for _, m in records
               if m["start"] < args.runs)  # fmt: skip
    print(f"omr-freq: resuming from {args.checkpoint}: {kept} of {args.runs} runs done",
          file=sys.stderr)  # fmt: skip


def _run_campaign(args: argparse.Namespace, campaign: object) -> object:
    from omr_freq.campaigns import montecarlo
    from omr_freq.campaigns.runner import RETRIES

    if args.checkpoint is not None and args.checkpoint.exists() and not args.quiet:
        _say_resume(args, campaign)
    executor = "serial" if args.jobs == 1 else args.jobs
    result = montecarlo.run(
        campaign, args.runs, args.seed, executor, progress=not args.quiet and sys.stderr.isatty(),
        checkpoint=args.checkpoint, retries=RETRIES if args.retries is None else args.retries,
    )  # fmt: skip
    if result.retries and not args.quiet:
        print(f"omr-freq: {result.retries} chunk attempt(s) retried after a lost worker or an "
              "error; the numbers do not depend on it", file=sys.stderr)  # fmt: skip
    return result


def _cmd_montecarlo(args: argparse.Namespace) -> int:
    from omr_freq.errors import CampaignInterrupted

    try:
        return _montecarlo(args)
    except CampaignInterrupted as exc:
        return _interrupted(exc, args.argv, args.checkpoint)
    except KeyboardInterrupt:  # before or after the campaign's runs: nothing of them is lost
        print("omr-freq: interrupted", file=sys.stderr)
        return 130


def _montecarlo(args: argparse.Namespace) -> int:
    from omr_freq.analysis import metrics
    from omr_freq.io import atomic_path
    from omr_freq.studies.arm.scenarios import ARM_SCENARIO_NAMES
    from omr_freq.studies.ren2020.robustness import summary_dict

    if _canonical(args.scenario, ARM_SCENARIO_NAMES) in ARM_SCENARIO_NAMES:
        return _montecarlo_arm(args)
    _check_montecarlo(args)
    campaign, knobs = _montecarlo_campaign(args)
    result = _run_campaign(args, campaign)
    summary = summary_dict(result)
    if args.accuracy:
        errors = result.accuracy(args.accuracy)
        summary["accuracy"] = {  # a pair whose re-runs all failed has no error to report: null
            "draws_per_pair": args.accuracy,
            "reference": "DOP853 rtol 1e-10 atol 1e-12",
            "units": "m for x and y, rad for theta",
            "max_q_error": {
                f"{o}+{c}": max((float(v) for v in e if math.isfinite(v)), default=None)
                for (o, c), e in errors.items()
            },
        }
    channel = result.campaign.channels[0] if len(result.campaign.channels) == 1 else "x"
    names = {k for stats in summary["pairs"].values() for k in stats}
    units = metrics.units_of(sorted(names), channel)
    if "accuracy" in summary:
        units["max_q_error"] = "m (x, y), rad (theta)"
    summary["units"] = units
    summary["config"] = _montecarlo_config(args, result, knobs)
    if args.out is not None:
        with atomic_path(args.out, "--out") as tmp:
            if args.out.suffix.lower() == ".csv":
                result.to_pandas().to_csv(tmp, index=False)
            else:
                frame = result.to_pandas()
                payload = summary | {"per_run": json.loads(frame.to_json(orient="records"))}
                tmp.write_text(json.dumps(payload, indent=1), encoding="utf-8")
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_montecarlo(args, summary)
    return 0


def _montecarlo_arm(args: argparse.Namespace) -> int:
    """``montecarlo arm-step`` / ``arm-track``: every observer x controller pair of the arm on
    the same draws of the simulated arm (m2, l2, I1, I2 each uniform +-``--uncertainty``); the
    grid-free joint indices, medians and 5-95 % ranges."""
    from dataclasses import replace

    from omr_freq.analysis import metrics
    from omr_freq.errors import ParameterError
    from omr_freq.studies.arm.scenarios import (
        ARM_SCENARIO_NAMES,
        ARM_UNCERTAINTY,
        arm_campaign,
    )
    from omr_freq.studies.ren2020.robustness import summary_dict

    args.scenario = _canonical(args.scenario, ARM_SCENARIO_NAMES)
    if _sampled_asked(args) or args.accuracy or args.out is not None:
        raise ParameterError(
            f"{args.scenario!r}: the arm's campaigns run the continuous loop and report on "
            "stdout: drop the robot-as-built options, `--accuracy` and `--out`"
        )
    for flag in ("kp", "kd"):
        if getattr(args, flag, None) is not None:
            raise ParameterError(
                f"`--{flag}`: the arm's campaigns use kp = wc^2, kd = 2 wc (wc = 5 rad/s)"
            )
    _check_montecarlo_numbers(args)
    sc, rf = _arm_scenario_and_file(args)
    if rf is not None:
        sc = replace(sc, arm=rf.arm)
    wo = args.wo if args.wo is not None else (rf.wo if rf is not None else None)
    sc = sc if wo is None else replace(sc, wo=wo)
    observers = _pair_filter(args.observer, OBSERVERS, "--observer")
    controllers = _pair_filter(args.controller, ("lpd", "npd"), "--controller")
    params = dict.fromkeys(ARM_UNCERTAINTY, args.uncertainty) if args.uncertainty else {}
    campaign = arm_campaign(sc, observers, controllers, params)
    result = _run_campaign(args, campaign)
    summary = summary_dict(result)
    names = {k for stats in summary["pairs"].values() for k in stats}
    summary["units"] = metrics.units_of(sorted(names))
    summary["config"] = {
        "command": "montecarlo", "scenario": args.scenario, "runs": args.runs,
        "seed": args.seed, "uncertainty": args.uncertainty, "wo": sc.wo,
        "arm": {k: getattr(sc.arm, k) for k in ARM_UNCERTAINTY},
        "robot_file": None if rf is None else rf.to_dict(),
    }  # fmt: skip
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"{args.scenario}: {args.runs} runs, seed {args.seed}, +-{100 * args.uncertainty:g} % "
          f"on {', '.join(ARM_UNCERTAINTY)}")  # fmt: skip
    _print_pairs(summary)
    return 0


def _montecarlo_config(
    args: argparse.Namespace, result: object, knobs: dict[str, object]
) -> dict[str, object]:
    """``montecarlo --json``'s ``"config"``: the command's options that determine the numbers
    and :attr:`CampaignResult.config` (the draws, the integrator, the base loop's record)."""
    c = result.campaign  # type: ignore[attr-defined]
    cfg = _real_config(args, c.base.is_robot) if _sampled_asked(args) else None
    return (
        {"command": "montecarlo", "scenario": args.scenario}
        | result.config  # type: ignore[attr-defined]
        | {
            "uncertainty": args.uncertainty,
            "realistic": bool(args.realistic),
            "allow_unstable": bool(args.allow_unstable),
            "realism": None if cfg is None else _realism(cfg),
            "accuracy_draws": args.accuracy,
        }
        | knobs
    )


def _print_pairs(summary: dict) -> None:
    """A campaign summary's line per pair: each metric's median and 5-95 % band, with units."""
    for pair, stats in summary["pairs"].items():
        cells = "  ".join(
            f"{k} {v['median']:.4g} [{v['q05']:.4g}, {v['q95']:.4g}] {summary['units'][k]}"
            for k, v in stats.items()
        )
        print(f"  {pair:9s} {cells}")
    print(f"  (median [5 %, 95 %]; failed runs: {summary['failed_runs']})")


def _print_montecarlo(args: argparse.Namespace, summary: dict) -> None:
    where = ""
    if "sampled" in summary:
        s = summary["sampled"]
        where = f" (sampled, Ts = {s['Ts']:g} s, {s['design']})"
    print(
        f"{args.scenario}{where}: {args.runs} runs, seed {args.seed}, "
        f"+-{100 * args.uncertainty:g} % on m, Iv, p1"
    )
    _print_pairs(summary)
    it = summary["integrator"]
    print(f"  integrator: {it['method']} rtol {it['rtol']:g} atol {it['atol']:g}")
    if "accuracy" in summary:
        worst = max(
            (v for v in summary["accuracy"]["max_q_error"].values() if v is not None),
            default=math.nan,
        )
        print(
            f"  largest |q| error over the first {args.accuracy} draws of every pair: "
            f"{worst:.2e} (m, rad; against DOP853 at rtol 1e-10)"
        )


def _cmd_report(args: argparse.Namespace) -> int:
    from omr_freq.io import check_writable

    check_writable(args.out, "--out", (".pdf",))
    import matplotlib

    matplotlib.use("Agg")
    from omr_freq.report import build_report

    def say(msg: str) -> None:
        print(f"[report] {msg}", file=sys.stderr, flush=True)

    design, _ = _design(args)
    path = build_report(args.out, progress=say, design=design)  # type: ignore[arg-type]
    print(f"wrote {path}")
    return 0


# --- the loop commands: margins, tune, export-c, tf --pid (issue 13) ------------------------


def _robot_file(path: Path | None) -> object:
    """The robot of a robot file as RobotParams (None: the paper's robot), read by
    :func:`omr_freq.robotfile.load_robot_file` (its errors name the file, the key and the fix)."""
    return None if path is None else _load_robot(path).robot


def _robot_record(path: Path | None, robot: object) -> dict[str, object]:
    """The JSON config's robot: where it came from and its values (``robot`` None: the paper's)."""
    from dataclasses import asdict

    from omr_freq.params import RobotParams

    return {
        "robot_source": str(path) if path is not None else "paper (Table 1)",
        "robot": asdict(robot or RobotParams()),  # type: ignore[call-overload]
    }


def _load_robot(path: Path | None) -> object:
    """The :class:`~omr_freq.robotfile.RobotFile` of ``--robot`` (None when not given)."""
    from omr_freq.robotfile import load_robot_file

    return None if path is None else load_robot_file(path)


def _gain_args(p: argparse.ArgumentParser, what: str) -> None:
    # analysis.margins' KP_TRACKING, KD_TRACKING, without importing python-control to build the
    # parser (``omr-freq --version`` and ``--help`` start in a fraction of a second).
    from omr_freq.controllers.pd import LPD_EXPERIMENT

    KP_TRACKING, KD_TRACKING = LPD_EXPERIMENT.Kp, LPD_EXPERIMENT.Kd
    p.add_argument(
        "--kp",
        type=float,
        default=KP_TRACKING,
        help=f"PD gain kp in 1/s^2 {what} (default {KP_TRACKING:g})",
    )
    p.add_argument(
        "--kd",
        type=float,
        default=KD_TRACKING,
        help=f"PD gain kd in 1/s {what} (default {KD_TRACKING:g})",
    )


def _add_tf_pid(t: argparse.ArgumentParser) -> None:
    """``tf ... --pid``: the equivalent PID of the observer with the PD."""
    t.add_argument(
        "--pid",
        action="store_true",
        help="print the equivalent two-degree-of-freedom PID of the observer with the "
        "PD (tau = M qd'' - C(s) e); numbers with --wo",
    )
    _gain_args(t, "for --pid with --wo")
    t.add_argument(
        "--channel",
        choices=("x", "y", "theta"),
        default="x",
        help="channel whose inertia M the numbers of --pid use (default x)",
    )
    t.add_argument("--robot", type=Path, default=None, help="robot file (TOML, [robot] table)")


def _add_loop_commands(sub: argparse._SubParsersAction) -> None:
    """The ``margins``, ``tune`` and ``export-c`` subcommands."""
    _add_margins_command(sub)
    _add_tune_command(sub)
    _add_export_c_command(sub)


def _add_margins_command(sub: argparse._SubParsersAction) -> None:
    from omr_freq.observers.designs import DESIGNS

    m = sub.add_parser("margins", help="loop margins per observer and channel (S, T, delay)")
    m.add_argument(
        "--observer",
        default="all",
        type=_name((*OBSERVERS, "all")),
        choices=(*OBSERVERS, "all"),
        help="observer (default all)",
    )
    m.add_argument("--wo", type=_wo, default=5.0, help="observer bandwidth in rad/s (default 5)")
    _gain_args(m, "(the tracking scenarios')")
    m.add_argument(
        "--channel", default="all", choices=("x", "y", "theta", "all"), help="channel (default all)"
    )
    m.add_argument(
        "--ts",
        type=float,
        default=None,
        help="sample time in s: the sampled loop (ZOH plant, discrete observer); "
        "default the continuous loop",
    )
    m.add_argument(
        "--design",
        default="current",
        choices=DESIGNS,
        help="discrete observer of the sampled loop (default current)",
    )
    m.add_argument(
        "--delay-samples",
        type=int,
        default=0,
        help="transport/computation delay of the sampled loop in samples (default 0)",
    )
    m.add_argument(
        "--cutoff",
        type=float,
        default=None,
        help="velocity from the realistic robot's differentiator with this cut-off in "
        "rad/s (default: the velocity measured)",
    )
    m.add_argument("--robot", type=Path, default=None, help="robot file (TOML, [robot] table)")
    m.add_argument("--json", action="store_true", help="print the margins as JSON")
    _add_quiet(m)
    m.add_argument(
        "--plot", type=Path, default=None, help="write |S| and |T| per channel (.png, .svg or .pdf)"
    )


def _add_tune_command(sub: argparse._SubParsersAction) -> None:
    tn = sub.add_parser("tune", help="the largest wo that meets margin and noise constraints")
    tn.add_argument("--observer", required=True, type=_name(OBSERVERS), choices=OBSERVERS)
    tn.add_argument(
        "--noise-mm",
        type=float,
        default=2.0,
        help="position noise std in mm (default 2, OptiTrack)",
    )
    tn.add_argument("--ts", type=float, default=0.01, help="sample time in s (default 0.01)")
    tn.add_argument(
        "--min-delay-margin",
        type=float,
        default=0.05,
        help="smallest delay margin in s (default 0.05)",
    )
    tn.add_argument(
        "--min-phase-margin",
        type=float,
        default=45.0,
        help="smallest phase margin in deg (default 45)",
    )
    tn.add_argument(
        "--max-noise-std",
        type=float,
        default=None,
        help="largest std of F^ from the position noise in N (default: none)",
    )
    tn.add_argument("--robot", type=Path, default=None, help="robot file (TOML, [robot] table)")
    tn.add_argument("--json", action="store_true", help="print the choice as JSON")
    _add_quiet(tn)
    tn.add_argument(
        "--plot",
        type=Path,
        default=None,
        help="write the trade-off behind the choice (.png, .svg or .pdf)",
    )


def _add_export_c_command(sub: argparse._SubParsersAction) -> None:
    ec = sub.add_parser("export-c", help="write a discrete observer as a C99 header")
    ec.add_argument("observer", help="teso, reso, seso or geso (a direct discrete design)")
    ec.add_argument("--wo", type=_wo, required=True, help="observer bandwidth in rad/s")
    ec.add_argument("--ts", type=float, required=True, help="sample time in s")
    ec.add_argument(
        "--design", required=True, choices=("current", "predictive"), help="direct discrete design"
    )
    ec.add_argument(
        "--channel",
        default="x",
        choices=("x", "y", "theta"),
        help="channel (its inertia M; default x)",
    )
    ec.add_argument("--robot", type=Path, default=None, help="robot file (TOML, [robot] table)")
    ec.add_argument(
        "--prefix", default="omr_observer", help="C identifier prefix (default omr_observer)"
    )
    _gain_args(ec, "the sampled loop is checked with")
    ec.add_argument("--out", type=Path, required=True, help="the header to write (.h)")
    _add_rival_options(ec, ("extended_order",))


def _add_describe_command(sub: argparse._SubParsersAction) -> None:
    d = sub.add_parser(
        "describe", help="faleso's describing-function view: its gains per error amplitude"
    )
    d.add_argument("observer", type=str.lower, help="faleso (the nonlinear rival)")
    d.add_argument("--wo", type=_wo, default=5.0, help="observer bandwidth in rad/s (default 5)")
    d.add_argument("--amplitudes", type=float, nargs="+", default=None, metavar="A",
                   help="error amplitudes in m (default 0.001 ... 1)")  # fmt: skip
    d.add_argument("--fal-alpha", type=float, nargs=2, default=None, metavar=("A2", "A3"),
                   help="fal exponents of corrections 2 and 3 (default 0.5 0.25)")  # fmt: skip
    d.add_argument("--fal-delta", type=float, default=None, metavar="M",
                   help="half-width of fal's linear zone in m (default 0.01)")  # fmt: skip
    d.add_argument("--json", action="store_true", help="print the table as JSON")
    d.add_argument("--plot", type=Path, default=None, metavar="FILE",
                   help="also draw N(A), phase lag and bandwidth (.png, .svg, .pdf)")  # fmt: skip


def _cmd_describe(args: argparse.Namespace) -> int:
    from omr_freq.analysis.describing import (
        DEFAULT_AMPLITUDES,
        check_describable,
        describe,
        table_rows,
    )
    from omr_freq.observers.continuous import Observer
    from omr_freq.observers.tuning import ObserverTuning

    check_describable(args.observer)
    knobs = {"fal_alpha": args.fal_alpha, "fal_delta": args.fal_delta}
    tuning = ObserverTuning(**{k: v for k, v in knobs.items() if v is not None})
    if args.plot is not None:
        from omr_freq import figures
        from omr_freq.io import check_writable

        check_writable(args.plot, "--plot", figures.FIGURE_SUFFIXES)  # fail before computing
    amplitudes = DEFAULT_AMPLITUDES if args.amplitudes is None else args.amplitudes
    view = describe(Observer(args.observer, args.wo, tuning=tuning), amplitudes=amplitudes)
    if args.json:
        d = view.to_dict()
        units = {k: _QUANTITY_UNITS[k] for k in d if k in _QUANTITY_UNITS}
        units["teso"] = {k: _QUANTITY_UNITS[k] for k in d["teso"]}
        config = {"command": "describe", "observer": args.observer, "wo": args.wo,
                  "fal_alpha": list(tuning.fal_alpha), "fal_delta": tuning.fal_delta,
                  "amplitudes": list(amplitudes), "version": __version__}  # fmt: skip
        print(json.dumps(d | {"units": units, "config": config}, indent=2))
    else:
        print(f"faleso at wo = {view.wo:g} rad/s, fal_alpha = {view.alpha}, fal_delta = "
              f"{view.delta:g} m (TESO: gain {view.teso_gain_1:.4f}, phase lag "
              f"{view.teso_phase_lag_deg_1:.2f} deg at 1 rad/s, bandwidth "
              f"{view.teso_bandwidth:.3f} rad/s)")  # fmt: skip
        print(f"{'A (m)':>10} {'N2':>9} {'N3':>9} {'gain@1':>9} {'lag@1 deg':>10} {'bw rad/s':>9}")
        for a, n2, n3, g, ph, bw in table_rows(view):
            print(f"{a:>10.4g} {n2:>9.4g} {n3:>9.4g} {g:>9.4f} {ph:>10.2f} {bw:>9.3f}")
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        from omr_freq import figures
        from omr_freq.figures_describing import describing_figure

        figures.save(describing_figure(view), args.plot, "--plot")
    return 0


def _cmd_tf_pid(args: argparse.Namespace) -> int:
    from omr_freq.analysis.pid import equivalent_pid
    from omr_freq.params import RobotParams

    e = equivalent_pid(args.observer)
    params = _robot_file(args.robot) or RobotParams()
    M_j = params.M_channel(args.channel)  # type: ignore[attr-defined]
    exprs = {
        "feedback": e.feedback,
        "feedforward": e.feedforward,
        "Ki": e.Ki,
        "Kp": e.Kp,
        "Kd": e.Kd,
        "filter": e.filter,
        "observer_gain": e.observer_gain,
        "observer_filter": e.observer_filter,
    }
    numbers: dict[str, object] = {}
    if args.wo is not None:
        exprs = e.substitute(args.wo, args.kp, args.kd, M_j)
        numbers = {
            "wo": args.wo,
            "kp": args.kp,
            "kd": args.kd,
            "channel": args.channel,
            "M": M_j,
            **e.numeric(args.wo, args.kp, args.kd, M_j),
        }
    if args.json:
        out = {"observer": args.observer, "form": "tau = feedforward qd - feedback e, e = q - qd"}
        print(json.dumps(out | {k: str(v) for k, v in exprs.items()} | numbers, indent=2))
        return 0
    print(
        f"{args.observer.upper()} + PD on the measured states as a 2-DOF PID "
        "(tau = C_ff qd - C(s) e, e = q - qd):"
    )
    for k, v in exprs.items():
        print(f"  {k}: {v}")
    if numbers:
        n = numbers
        print(
            f"  at wo = {args.wo:g} rad/s, kp = {args.kp:g}, kd = {args.kd:g}, M_{args.channel} "
            f"= {M_j:.6g}: Ki = {n['Ki']:.6g}, Kp = {n['Kp']:.6g}, Kd = {n['Kd']:.6g} (the PID "
            f"of C's expansion about s = 0); measured PD {M_j * args.kp:.6g} + "
            f"{M_j * args.kd:.6g} s plus the observer's PID Ki_o = {n['Ki_o']:.6g}, Kp_o = "
            f"{n['Kp_o']:.6g}, Kd_o = {n['Kd_o']:.6g} behind observer_filter"
        )
    else:
        print("  (symbols: omega_o = wo, k_p, k_d, M the channel's inertia; give --wo for numbers)")
    return 0


def _print_margins(ms: Sequence[object]) -> None:
    def f(v: object, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    head = (
        "observer",
        "ch",
        "stable",
        "w_c rad/s",
        "PM deg",
        "GM dB",
        "DM s",
        "disk",
        "|S|max",
        "|T|max",
    )
    print("  ".join(f"{h:>9}" for h in head))
    for m in ms:
        gm = ",".join(f"{g:.3g}" for g in m.gain_margins_db) if m.stable else "-"  # type: ignore[attr-defined]
        gm = gm or "inf"
        cells = (
            m.observer,
            m.channel,
            "yes" if m.stable else "NO",
            f(m.crossover_rad_s, ".4g"),  # type: ignore[attr-defined]
            f(m.phase_margin_deg, ".4g"),
            gm,
            f(m.delay_margin_s, ".4g"),  # type: ignore[attr-defined]
            f(m.disk_margin, ".3g"),
            f(m.sensitivity_peak, ".4g"),  # type: ignore[attr-defined]
            f(m.complementary_sensitivity_peak, ".4g"),
        )  # type: ignore[attr-defined]
        print("  ".join(f"{c:>9}" for c in cells))


def _cmd_margins(args: argparse.Namespace) -> int:
    from omr_freq.analysis.margins import check_gains, margins_table
    from omr_freq.errors import ParameterError
    from omr_freq.models.actuation import Sensors
    from omr_freq.observers.discrete import check_Ts

    check_gains(args.kp, args.kd)
    if args.ts is not None:
        check_Ts(args.ts)
    elif args.delay_samples:
        raise ParameterError("`--delay-samples` needs the sampled loop: give `--ts`")
    elif _given(args, "design"):
        _warn(
            f"`--design` {args.design} has no effect without `--ts` (the continuous loop has no "
            "discrete observer); ignored"
        )
    if args.plot is not None:
        from omr_freq.figures import FIGURE_SUFFIXES
        from omr_freq.io import check_writable

        check_writable(args.plot, "--plot", FIGURE_SUFFIXES)
    sensors = None
    if args.cutoff is not None:
        sensors = Sensors(velocity="filtered", cutoff_rad_s=args.cutoff)
    observers = OBSERVERS if args.observer == "all" else (args.observer,)
    channels = ("x", "y", "theta") if args.channel == "all" else (args.channel,)
    _say_stage(args, "the loops' margins per observer and channel ...")
    robot = _robot_file(args.robot)
    ms = margins_table(
        observers,
        channels,
        args.wo,
        args.kp,
        args.kd,
        params=robot,
        Ts=args.ts,
        design=args.design,
        delay_samples=args.delay_samples,
        sensors=sensors,
    )
    if args.plot is not None and not any(m.stable for m in ms):
        _warn(f"`--plot`: no figure written to {args.plot}: every loop is unstable (no margins)")
    if args.plot is not None and any(m.stable for m in ms):
        import matplotlib

        matplotlib.use("Agg")
        from omr_freq.figures import save
        from omr_freq.figures_loop import sensitivity_figure

        print(f"wrote {save(sensitivity_figure(ms), args.plot, '--plot')}", file=sys.stderr)
    if args.json:
        settings = {
            "wo": args.wo,
            "kp": args.kp,
            "kd": args.kd,
            "Ts": args.ts,
            "design": args.design if args.ts is not None else None,
            "delay_samples": args.delay_samples,
            "velocity_cutoff_rad_s": args.cutoff,
        }
        from omr_freq import __version__
        from omr_freq.analysis.metrics import units_of

        records = [m.to_dict() for m in ms]
        numbers = [k for r in records for k in r if k not in ("observer", "channel", "stable")]
        units = units_of(dict.fromkeys(numbers))
        config = {
            "command": "margins",
            "observers": list(observers),
            "channels": list(channels),
            **settings,
            "controller": "lpd",
            "gains": {"Kp": args.kp, "Kd": args.kd},
            "velocity": "filtered" if args.cutoff is not None else "measured",
            "broken_at": "plant input",
            **_robot_record(args.robot, robot),
            "version": __version__,
        }
        out = {"margins": records, "settings": settings, "units": units, "config": config}
        print(json.dumps(out, indent=2))
        return 0
    loop = (
        "continuous loop"
        if args.ts is None
        else f"sampled loop, Ts = {args.ts:g} s, {args.design} design, delay "
        f"{args.delay_samples} samples"
    )
    print(
        f"Loop broken at the plant input, wo = {args.wo:g} rad/s, kp = {args.kp:g}, "
        f"kd = {args.kd:g}, {loop}:"
    )
    _print_margins(ms)
    if not all(m.stable for m in ms):
        print("  NO: the closed loop is unstable, so it has no margins")
    return 0


#: Units of the design and analysis quantities in the JSON of ``tune``, ``describe`` and ``tf``
#: (the metrics' are :data:`omr_freq.analysis.metrics.UNITS`).
_QUANTITY_UNITS = {
    "wo": "rad/s", "kp": "1/s^2", "kd": "1/s", "Ts": "s", "noise_mm": "mm", "noise_std_N": "N",
    "delay_margin_s": "s", "phase_margin_deg": "deg", "min_delay_margin_s": "s",
    "min_phase_margin_deg": "deg", "max_noise_std_N": "N", "amplitude_m": "m", "fal_delta": "m",
    "fal_alpha": "1", "gain_1": "1", "phase_lag_deg_1": "deg", "bandwidth_rad_s": "rad/s",
    "N2": "m^(alpha_2 - 1)", "N3": "m^(alpha_3 - 1)", "peak_estimation_error_N": "N",
}  # fmt: skip


def _tune_record(args: argparse.Namespace, d: dict, robot: object) -> dict:
    """``tune --json``'s "units" and "config" (``robot``: the file's, None for the paper's)."""
    from omr_freq.analysis.metrics import units_of

    margins = sorted({k for m in d["margins"] for k in m} - {"observer", "channel", "stable"})
    units = {k: _QUANTITY_UNITS[k] for k in d if k in _QUANTITY_UNITS}
    tracking = {k: _QUANTITY_UNITS.get(k) or units_of([k])[k] for k in d["tracking"]}
    units |= {"constraints": {k: _QUANTITY_UNITS[k] for k in d["constraints"]},
              "margins": units_of(margins), "tracking": tracking}  # fmt: skip
    config = {
        "command": "tune", "observer": args.observer, "Ts": args.ts, "noise_mm": args.noise_mm,
        "constraints": {"min_delay_margin_s": args.min_delay_margin,
                        "min_phase_margin_deg": args.min_phase_margin,
                        "max_noise_std_N": args.max_noise_std},
        **_robot_record(args.robot, robot), "version": __version__,
    }  # fmt: skip
    return {"units": units, "config": config}


def _cmd_tune(args: argparse.Namespace) -> int:
    from omr_freq.analysis.tuning import BINDING_LABELS, Constraints, tune

    if args.plot is not None:
        from omr_freq.figures import FIGURE_SUFFIXES
        from omr_freq.io import check_writable

        check_writable(args.plot, "--plot", FIGURE_SUFFIXES)
    cons = Constraints(args.min_delay_margin, args.min_phase_margin, args.max_noise_std)
    _say_stage(args, f"sweeping wo for {args.observer.upper()}: margins, noise and tracking ...")
    robot = _robot_file(args.robot)
    r = tune(args.observer, args.ts, args.noise_mm, cons, params=robot)
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        from omr_freq.figures import save
        from omr_freq.figures_loop import tradeoff_figure

        fig = tradeoff_figure([r.tradeoff], [r], cons)
        print(f"wrote {save(fig, args.plot, '--plot')}", file=sys.stderr)
    d = r.to_dict()
    if args.json:
        print(json.dumps(d | _tune_record(args, d, robot), indent=2))
        return 0
    tr = r.tracking
    print(
        f"{args.observer.upper()} at Ts = {r.Ts:g} s, position noise {r.noise_mm:g} mm: "
        f"wo = {r.wo:.4g} rad/s (kp = {r.kp:.4g}, kd = {r.kd:.4g}), bound by "
        f"{BINDING_LABELS[r.binding]}"
    )
    print(
        f"  delay margin {d['delay_margin_s']:.4g} s, phase margin "
        f"{d['phase_margin_deg']:.4g} deg, std of F^ {r.noise_std_N:.4g} N"
    )
    if tr:
        print(
            f"  circle on the realistic robot: IAExy {tr['iae_xy']:.4g} m s, MAExy "
            f"{tr['mae_xy']:.4g} m, IAEtheta {tr['iae_theta']:.4g} rad s, peak |F^ - F| "
            f"{tr['peak_estimation_error_N']:.4g} N in the first 10/wo s, peak voltage "
            f"{tr['peak_voltage']:.3g} V"
        )
    return 0


def _cmd_export_c(args: argparse.Namespace) -> int:
    from omr_freq.export_c import C_OBSERVERS, write_c_header
    from omr_freq.io import check_writable

    args.observer = _canonical(args.observer, C_OBSERVERS)
    tuning = _tuning(args, (args.observer,))
    check_writable(args.out, "--out", (".h",))
    h = write_c_header(
        args.out,
        args.observer,
        args.wo,
        args.ts,
        args.design,
        channel=args.channel,
        params=_robot_file(args.robot),
        prefix=args.prefix,
        kp=args.kp,
        kd=args.kd,
        tuning=tuning,
    )
    print(
        f"wrote {args.out} ({h.observer.observer.upper()}, {h.observer.design} design, wo = "
        f"{h.observer.wo:g} rad/s, Ts = {h.observer.Ts:g} s, channel {h.channel}, "
        f"{h.observer.sys.nstates} states)"
    )
    return 0


def _closed_pipe() -> int:
    """The reader went away: point stdout at devnull so the interpreter's final flush cannot
    fail again (Python docs, "Note on SIGPIPE"), and end quietly with 128 + SIGPIPE."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout without a file descriptor (captured by a test)
        pass
    return 141


def _add_rivals_command(sub: argparse._SubParsersAction) -> None:
    rv = sub.add_parser(
        "rivals",
        help="every observer (the paper's three and the rivals) at equal noise, and the rivals' "
        "claims",
    )
    rv.add_argument("--json", action="store_true", help="print the comparison as JSON")
    rv.add_argument("--plot", type=Path, default=None, metavar="FILE",
                    help="also draw the trade-off curves (.png, .svg, .pdf)")  # fmt: skip
    rv.add_argument("--quiet", action="store_true", help="no progress on stderr (a terminal only)")
    _add_knobs(rv)  # the comparison on that robot, at that wo, with those LPD gains


def _finite_or_none(v: object) -> object:
    """``v`` with every NaN (a loop that could not be run) as None: JSON has no NaN."""
    if isinstance(v, dict):
        return {k: _finite_or_none(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_finite_or_none(x) for x in v]
    return None if isinstance(v, float) and math.isnan(v) else v


def _rivals_json(res: object) -> dict[str, object]:
    from omr_freq import __version__
    from omr_freq.observers.tuning import ObserverTuning
    from omr_freq.studies.rivals import comparison as cmp

    trade = res.trade  # type: ignore[attr-defined]
    return _finite_or_none(
        {
            "sweep": {n: [p.to_dict() for p in pts] for n, pts in trade.points.items()},
            "target_noise_n": res.target_n,  # type: ignore[attr-defined]
            "equal_noise": {
                n: None if p is None else p.point.to_dict() | {"tracking_iae_xy": dict(p.tracking)}
                for n, p in res.equal.items()  # type: ignore[attr-defined]
            },
            "scorecards": dict(res.scorecards),  # type: ignore[attr-defined]
            "claims": [c.to_dict() for c in res.claims],  # type: ignore[attr-defined]
            "units": cmp.SCORECARD_UNITS
            | {
                "wo": "rad/s",
                "noise_std_n": "N",
                "peak_n": "N",
                "lag_deg": "deg",
                "gain": "",
                "tracking_iae_xy": "m s",
                "target_noise_n": "N",
            },
            "config": {
                "command": "rivals",
                "wos": list(trade.wos),
                "lag_omega_rad_s": cmp.LAG_OMEGA,
                "sampled_design": cmp.SAMPLED_DESIGN,
                "tracking_cases": list(cmp.TRACKING_CASES),
                "tuning": dict(vars(ObserverTuning())),
                "version": __version__,
            },
        }
    )


def _cmd_rivals(args: argparse.Namespace) -> int:
    from omr_freq.studies.rivals.results import rivals

    if args.plot is not None:
        from omr_freq.figures import FIGURE_SUFFIXES
        from omr_freq.io import check_writable

        check_writable(args.plot, "--plot", FIGURE_SUFFIXES)  # fail before computing
    design, knobs = _design(args)
    show = sys.stderr.isatty() and not args.quiet
    say = (lambda m: print(f"[rivals] {m}", file=sys.stderr)) if show else None
    res = rivals(progress=say, design=design)
    if args.json:
        out = _rivals_json(res)
        out["config"] |= {"design": design.to_dict(), "knobs": knobs}  # type: ignore[operator]
        print(json.dumps(out, indent=2))
    else:
        if not design.is_paper:
            print(design.heading().replace("Claims evaluated", "Compared"))
        print(f"every observer at the F^ noise of TESO at wo = {design.wo:g} rad/s "
              f"({res.target_n:.4g} N, realistic sensors, at rest):")  # fmt: skip
        print(f"{'observer':<9} {'wo rad/s':>9} {'peak N':>9} {'lag deg':>8} "
              f"{'IAExy circle NPD realistic m s':>31}")  # fmt: skip
        for n, p in res.equal.items():
            if p is None:
                print(f"{n:<9} {'not reached in the sweep':>40}")
                continue
            pt = p.point
            print(f"{n:<9} {pt.wo:>9.4g} {pt.peak_n:>9.4g} {pt.lag_deg:>8.2f} "
                  f"{p.tracking['circle/npd/realistic']:>31.4g}")  # fmt: skip
        width = max(len(c.id) for c in res.claims)
        for c in res.claims:
            print(f"{c.id:<{width}}  {c.verdict:<6}  {c.explanation}")
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        from omr_freq import figures
        from omr_freq.figures_rivals import tradeoff_curves

        fig = tradeoff_curves(res.trade, res.equal, res.target_n)
        print(f"wrote {figures.save(fig, args.plot, '--plot')}", file=sys.stderr)
    return 0


_COMMANDS = {
    "claims": _cmd_claims,
    "tf": _cmd_tf,
    "bode": _cmd_bode,
    "simulate": _cmd_simulate,
    "montecarlo": _cmd_montecarlo,
    "report": _cmd_report,
    "margins": _cmd_margins,
    "tune": _cmd_tune,
    "export-c": _cmd_export_c,
    "describe": _cmd_describe,
    "rivals": _cmd_rivals,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``omr-freq`` with ``argv`` (default ``sys.argv[1:]``); return the exit code."""
    parser = build_parser()
    limit_blas_threads()  # a command's matrices are small (omr_freq.threads)
    try:
        args = parser.parse_args(argv)
        args.argv = list(sys.argv[1:] if argv is None else argv)  # what was asked, to repeat it
        code = _COMMANDS[args.command](args)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler below
        return code
    except BrokenPipeError:
        return _closed_pipe()
    except _Exit as exc:  # --help, --version
        sys.stdout.flush()
        return exc.status
    except _UsageError as exc:
        print(f"omr-freq: error: {exc}", file=sys.stderr)
        return 2
    except (OmrFreqError, OSError) as exc:
        print(f"omr-freq: error: {_as_typed(str(exc), argv)}", file=sys.stderr)
        return 2


#: The library's parameter names and the flags that set them, for messages in the user's words.
_FLAGS_OF = {
    "sigma_xy_mm": ("--noise-mm",), "noise_mm": ("--noise-mm",), "cutoff_rad_s": ("--cutoff",),
    "coulomb_n": ("--friction",), "delay_samples": ("--delay", "--delay-samples"),
    "Ts": ("--ts",), "u_limit_v": ("--saturation",), "rel_m": ("--mismatch",),
    "rel_Iv": ("--mismatch",), "rel_p1": ("--mismatch",), "design": ("--design",),
    "extended_order": ("--extended-order",), "cascade_ratio": ("--cascade-ratio",),
    "tv_start_fraction": ("--tv-start-fraction",), "tv_rate": ("--tv-rate",),
    "fal_alpha": ("--fal-alpha",), "fal_delta": ("--fal-delta",),
}  # fmt: skip


def _as_typed(message: str, argv: Sequence[str] | None) -> str:
    """``message`` with each library parameter name (`sigma_xy_mm`) replaced by the flag the
    user typed for it (`--noise-mm`)."""
    typed = {a.split("=", 1)[0] for a in (sys.argv[1:] if argv is None else argv)}
    for name, flags in _FLAGS_OF.items():
        flag = next((f for f in flags if f in typed), None)
        if flag is not None:
            message = message.replace(f"`{name}`", f"`{flag}`")
    return message


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
