"""``make bench``: the compiled loop (``sim.solve``, backend numba) against python-control and
solve_ivp (``sim.solve``, backend scipy), all on one definition of the loop.

Cases (medians over repeats, every baseline run in this same process):

* single: one 30 s circle run of the paper's loop (robot + SESO + NPD, 12 states), output grid
  0.01 s, by python-control (``interconnect`` of nlsys/ss blocks, and one monolithic ``nlsys``,
  each at its default solver settings and at a tolerance matched to the compiled loop's
  accuracy), solve_ivp (``backend="scipy"``) and the compiled loop; accuracy = max |q| error on
  the grid (x, y in m, theta in rad, as the targets state it: "max |q| error at most 1e-6 m")
  against
  the compiled loop at rtol 1e-10 (checked against solve_ivp at rtol 1e-10 as well);
* methods_tried: the integrators tried against the compiled RK45 (Rodas4, ROS34PW2 with two
  Jacobian policies; :mod:`methods_tried`), on the circle (SESO + NPD) and the square (TESO +
  NPD), error against DOP853 at rtol 1e-10;
* cold: a fresh interpreter to the first compiled result (compiled code from numba's cache);
* montecarlo: 1000 runs of the 30 s circle with randomized parameters and initial conditions,
  both cores, and the accuracy of every one of those runs (each draw re-run on the grid at the
  campaign's settings and against DOP853 at rtol 1e-10);
* scaling: wall time for 10, 100, 1000 and 10000 runs;
* report: the whole ``omr-freq report`` (every figure and table, the 1000-run and 300-run
  campaigns, typst) in a fresh process, written to a temporary file.

Writes ``reports/benchmarks.json`` (atomically) and prints a table.
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import control as ct  # noqa: E402
from methods_tried import methods_tried, table  # noqa: E402

from omr_freq.campaigns import montecarlo as mc  # noqa: E402
from omr_freq.campaigns.runner import default_executor, worker_count  # noqa: E402
from omr_freq.sim import SolveOptions, solve  # noqa: E402
from omr_freq.sim.batch import batch_metrics, batch_of  # noqa: E402
from omr_freq.sim.control import closed_loop  # noqa: E402
from omr_freq.sim.pack import pack  # noqa: E402
from omr_freq.studies.ren2020.scenarios import scenario  # noqa: E402

DT = 0.01
_DEFAULT = mc.Campaign(scenario("circle"))
ENGINE_TOL = {"rtol": _DEFAULT.rtol, "atol": _DEFAULT.atol, "method": _DEFAULT.method}
DOP853_TOL = {"rtol": 5e-7, "atol": 1e-9, "method": "DOP853"}  # the campaigns' first default
MATCHED_TOL = {"rtol": 1e-7, "atol": 1e-9}  # solve_ivp/python-control tolerance for <= 1e-6 m
# The issues' targets: (value, where it comes from). The same measured figure can serve two.
TARGET_SOURCES = {
    "single_ratio_vs_interconnect": (1000.0, 'issue "One loop": "single circle run still at least '
                                     '1000x" (a whole SimulationResult vs the interconnect)'),
    "accuracy_m": (1e-6, 'issue "One loop": max |q| error at most 1e-6 m (single run and every '
                   "Monte Carlo run, against DOP853 rtol 1e-10)"),
    "cold_start_s": (1.5, 'issue "One loop": cold start, fresh process to the first result'),
    "montecarlo_runs_per_s": (2445.0, 'issue "One loop": Monte Carlo "at least today\'s", 2445 '
                              "runs/s measured before it"),
    "montecarlo_vs_interconnect": (33000.0, 'issue "Campaigns at 10x": 10 x 3300 Monte Carlo '
                                   "runs per interconnect-run time (runs/s x its median s)"),
    "single_ratio_vs_interconnect_10x": (3000.0, 'issue "Campaigns at 10x": single run at least '
                                         "3000x the interconnect"),
    "report_s": (12.9, 'issue "One loop": the report in a third of the 38.8 s measured before it'),
}  # fmt: skip
TARGETS = {k: v for k, (v, _) in TARGET_SOURCES.items()}
LOWER_IS_BETTER = ("accuracy_m", "cold_start_s", "report_s")


_MIN: dict[int, float] = {}  # fastest repeat of each timed call, by id of its result


def _median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    _MIN[id(out)] = min(times)  # this VM's speed drifts by 2x: the minimum is reported too
    return statistics.median(times), out


def _note(tol: dict) -> str:
    return f"{tol['method']} rtol {tol['rtol']:g} atol {tol['atol']:g}"


def _options(tol: dict, **kw: object) -> SolveOptions:
    return SolveOptions(tol["method"], tol["rtol"], tol["atol"], **kw)


def single() -> dict:
    loop = mc.scenario_loop(scenario("circle"), "seso", "npd")
    ref = solve(loop, SolveOptions("DOP853", 1e-10, 1e-12, dt_output=DT))
    ref_ivp = solve(loop, SolveOptions("DOP853", 1e-10, 1e-12, dt_output=DT), backend="scipy")
    t, x0 = ref.t, pack(loop).x0
    rows = []

    def add(name: str, seconds: float, q: np.ndarray, repeats: int, note: str, out: object) -> None:
        rows.append({
            "path": name, "median_s": seconds, "min_s": _MIN[id(out)], "repeats": repeats,
            "note": note, "max_q_error_m": float(np.abs(q - ref.q).max()),
        })  # fmt: skip

    blocks = closed_loop(loop.observer, loop.controller, loop.reference)
    mono = closed_loop(loop.observer, loop.controller, loop.reference, form="monolithic")
    for label, sys_, kw in (
        ("python-control interconnect", blocks, {}),
        ("python-control interconnect", blocks, {"solve_ivp_method": "DOP853",
                                                 "solve_ivp_kwargs": MATCHED_TOL}),
        ("python-control monolithic nlsys", mono, {}),
        ("python-control monolithic nlsys", mono, {"solve_ivp_method": "DOP853",
                                                   "solve_ivp_kwargs": MATCHED_TOL}),
    ):  # fmt: skip
        sec, resp = _median_time(
            lambda s=sys_, k=kw: ct.input_output_response(s, t, 0.0, x0, **k), 3
        )
        note = "defaults (RK45, rtol 1e-3)" if not kw else "DOP853 rtol 1e-7 atol 1e-9"
        add(label, sec, resp.outputs[:3].T, 3, note, resp)
    ivp = SolveOptions("DOP853", MATCHED_TOL["rtol"], MATCHED_TOL["atol"], dt_output=DT)
    sec, r = _median_time(lambda: solve(loop, ivp, backend="scipy"), 5)
    add("solve_ivp (backend scipy)", sec, r.q, 5, "DOP853 rtol 1e-7 atol 1e-9", r)
    for tol in (DOP853_TOL, ENGINE_TOL):
        opts = _options(tol, dt_output=DT)
        solve(loop, opts)
        sec, r = _median_time(lambda o=opts: solve(loop, o), 200)
        add("compiled: SimulationResult", sec, r.q, 200, _note(tol), r)
    # The rows above solve a loop packed once (Loop.memo), as the interconnect rows simulate a
    # system built once; what packing a new loop costs is this row.
    sec, pk = _median_time(lambda: pack(loop), 200)
    rows.append({
        "path": "compiled: packing a new loop", "median_s": sec, "min_s": _MIN[id(pk)],
        "repeats": 200, "note": "once per Loop (Loop.memo)", "max_q_error_m": None,
    })  # fmt: skip
    one = batch_of(loop, [loop.true_plant], [loop.q0], [loop.q_dot0])
    sec, m = _median_time(lambda: batch_metrics(one, _options(ENGINE_TOL)), 200)
    rows.append({
        "path": "compiled: metrics only (no grid)", "median_s": sec, "min_s": _MIN[id(m)],
        "repeats": 200, "note": "IAE/MAE/peaks, grid-free", "max_q_error_m": None,
    })  # fmt: skip
    base = rows[0]["median_s"]
    for row in rows:
        row["speedup_vs_interconnect_default"] = base / row["median_s"]
        row["speedup_min_vs_min"] = rows[0]["min_s"] / row["min_s"]
        row["speedup_vs_interconnect_matched"] = rows[1]["median_s"] / row["median_s"]
    return {
        "case": "30 s circle, SESO + NPD, 12 states, grid 0.01 s",
        "reference": "compiled DOP853 rtol 1e-10 atol 1e-12",
        "reference_vs_solve_ivp_1e-10_m": float(np.abs(ref.q - ref_ivp.q).max()),
        "rows": rows,
    }


COLD = (
    "import time; t0 = time.perf_counter(); "
    "from omr_freq.campaigns.montecarlo import scenario_loop; "
    "from omr_freq.scenarios import scenario; from omr_freq.sim import SolveOptions, solve; "
    "t1 = time.perf_counter(); "
    "r = solve(scenario_loop(scenario('circle'), 'seso', 'npd'), SolveOptions("
    f"{ENGINE_TOL['method']!r}, {ENGINE_TOL['rtol']!r}, {ENGINE_TOL['atol']!r}, dt_output=0.01)); "
    "t2 = time.perf_counter(); print(t1 - t0, t2 - t1, flush=True)"
)
IMPORT_CONTROL = (
    "import time; t0 = time.perf_counter(); import control; print(time.perf_counter() - t0)"
)


def cold() -> dict:
    """Spawn to first result (the target: the parent reads the child's line the moment the run
    has returned) and spawn to exit (adds the interpreter's teardown, about 0.25 s here)."""
    env = dict(os.environ)
    subprocess.run([sys.executable, "-c", COLD], check=True, env=env, cwd=ROOT,
                   capture_output=True)  # fmt: skip
    results, walls, imports, firsts = [], [], [], []
    for _ in range(5):
        t0 = time.perf_counter()
        argv = [sys.executable, "-c", COLD]
        with subprocess.Popen(argv, env=env, cwd=ROOT, text=True, stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL) as child:  # fmt: skip
            line = child.stdout.readline()  # type: ignore[union-attr]
            results.append(time.perf_counter() - t0)
            child.wait(timeout=120)
        walls.append(time.perf_counter() - t0)
        if child.returncode != 0:  # run it again to show why
            subprocess.run([sys.executable, "-c", COLD], check=True, env=env, cwd=ROOT)
        a, b = (float(v) for v in line.split())
        imports.append(a)
        firsts.append(b)
    ctl = subprocess.run([sys.executable, "-c", IMPORT_CONTROL], check=True, env=env, cwd=ROOT,
                         capture_output=True, text=True)  # fmt: skip
    return {
        "case": "fresh interpreter -> first 30 s circle result (numba cache warm)",
        "median_to_result_s": statistics.median(results),
        "median_wall_s": statistics.median(walls),
        "median_import_s": statistics.median(imports),
        "median_first_run_s": statistics.median(firsts),
        "import_python_control_alone_s": float(ctl.stdout.strip()),
    }


def _campaign() -> mc.Campaign:
    return mc.Campaign(
        scenario("circle"),
        parameters={"m": 0.2, "Iv": 0.2, "p0": 0.2, "p1": 0.2, "p2": 0.1},
        q0={"x": 0.05, "y": 0.05, "theta": 0.05},
        q_dot0=0.02,
    )


def montecarlo(baseline_s: float, ivp_s: float) -> dict:
    c = _campaign()
    mc.run(c, runs=100, seed=0)  # the shared pool up and warm
    times = []
    result = None
    for rep in range(9):  # repeats fall in two groups here (about 2100 and 2500 runs/s)
        t0 = time.perf_counter()
        result = mc.run(c, runs=1000, seed=rep)
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    # Accuracy of every run against DOP853 at rtol 1e-10 (same plant, same start).
    errors = result.accuracy(progress=False)[("seso", "npd")]
    scaling = []
    for n in (10, 100, 1000, 10000):
        reps = 1 if n == 10000 else 3
        sec = med if n == 1000 else _median_time(lambda n=n: mc.run(c, runs=n, seed=5), reps)[0]
        scaling.append({"runs": n, "median_s": sec, "runs_per_s": n / sec})
    return {
        "case": "1000 runs, 30 s circle, SESO + NPD, +-20 % m Iv p0 p1, +-10 % p2, q0 +-5 cm",
        "workers": worker_count(default_executor()),
        "median_s": med,
        "repeat_s": times,
        "runs_per_s": 1000 / med,
        "speedup_vs_interconnect_default": (1000 / med) * baseline_s,
        "speedup_vs_solve_ivp": (1000 / med) * ivp_s,
        "method": c.method,
        "rtol": c.rtol,
        "atol": c.atol,
        "accuracy_checked_runs": int(np.count_nonzero(np.isfinite(errors))),
        # the key of the first bench, when 10 runs were sampled: now every run is checked
        "max_q_error_m_sampled": float(np.nanmax(errors)),
        "median_q_error_m": float(np.nanmedian(errors)),
        "failed_runs": len(result.failures),
        "scaling": scaling,
    }


def report() -> dict:
    with tempfile.TemporaryDirectory(prefix="omr_freq_bench_") as tmp:
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "omr_freq", "report", "--out", str(Path(tmp) / "r.pdf")],
            check=True, cwd=ROOT, capture_output=True,
        )  # fmt: skip
        wall = time.perf_counter() - t0
    return {"case": "omr-freq report, fresh process (numba cache warm)", "wall_s": wall}


def main() -> int:
    t_start = time.perf_counter()
    s = single()
    rows = {(r["path"], r["note"]): r for r in s["rows"]}
    base = s["rows"][0]["median_s"]
    ivp = rows[("solve_ivp (backend scipy)", "DOP853 rtol 1e-7 atol 1e-9")]["median_s"]
    tried = methods_tried(repeats=21)
    c = cold()
    m = montecarlo(base, ivp)
    rep = report()
    eng = rows[("compiled: SimulationResult", _note(ENGINE_TOL))]
    verdict = {
        "single_ratio_vs_interconnect": eng["speedup_vs_interconnect_default"],
        "accuracy_m": max(eng["max_q_error_m"], m["max_q_error_m_sampled"]),
        "cold_start_s": c["median_to_result_s"],
        "montecarlo_runs_per_s": m["runs_per_s"],
        "montecarlo_vs_interconnect": m["speedup_vs_interconnect_default"],
        "single_ratio_vs_interconnect_10x": eng["speedup_vs_interconnect_default"],
        "report_s": rep["wall_s"],
    }
    met = {
        k: (v <= TARGETS[k]) if k in LOWER_IS_BETTER else (v >= TARGETS[k])
        for k, v in verdict.items()
    }
    out = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE"),
        "single": s,
        "methods_tried": tried,
        "cold": c,
        "montecarlo": m,
        "report": rep,
        "targets": TARGETS,
        "target_sources": {k: src for k, (_, src) in TARGET_SOURCES.items()},
        "measured": verdict,
        "met": met,
        "bench_seconds": time.perf_counter() - t_start,
    }
    reports = ROOT / "reports"
    reports.mkdir(exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=reports, suffix=".tmp", delete=False) as fh:
        json.dump(out, fh, indent=2)
        tmp = fh.name
    os.replace(tmp, reports / "benchmarks.json")

    print(f"single run: {s['case']}; accuracy vs {s['reference']}; systems built and loops "
          "packed once, outside the timed calls")  # fmt: skip
    print(f"{'path':32} {'settings':27} {'median':>10} {'min':>9} {'x interc.':>9} "
          f"{'(min)':>6} {'max|dq| m':>9}")  # fmt: skip
    for r in s["rows"]:
        err = "-" if r["max_q_error_m"] is None else f"{r['max_q_error_m']:.1e}"
        print(f"{r['path']:32} {r['note']:27} {r['median_s'] * 1e3:8.3f}ms "
              f"{r['min_s'] * 1e3:7.3f}ms {r['speedup_vs_interconnect_default']:9.0f} "
              f"{r['speedup_min_vs_min']:6.0f} {err:>9}")  # fmt: skip
    print(f"methods tried: {tried['case']}; accuracy vs {tried['reference']}")
    print("\n".join(table(tried)))
    print(f"cold start: {c['median_to_result_s']:.2f} s to the first result, "
          f"{c['median_wall_s']:.2f} s to exit (imports {c['median_import_s']:.2f} s, "
          f"first run {c['median_first_run_s'] * 1e3:.1f} ms; python-control import alone "
          f"{c['import_python_control_alone_s']:.2f} s)")  # fmt: skip
    print(f"monte carlo: {m['runs_per_s']:.0f} runs/s on {m['workers']} workers "
          f"({m['median_s']:.2f} s for 1000), x{m['speedup_vs_interconnect_default']:.0f} vs "
          f"interconnect, x{m['speedup_vs_solve_ivp']:.0f} vs solve_ivp; {m['method']} rtol "
          f"{m['rtol']:g}: max |dq| over all {m['accuracy_checked_runs']} runs "
          f"{m['max_q_error_m_sampled']:.1e} (median {m['median_q_error_m']:.1e})")  # fmt: skip
    print("scaling: " + ", ".join(f"{r['runs']} runs {r['median_s']:.3f} s" for r in m["scaling"]))
    print(f"report: {rep['wall_s']:.1f} s for the whole omr-freq report (one run)")
    for k, v in verdict.items():
        print(f"target {k}: {v:.4g} (target {TARGETS[k]:g}) -> {'met' if met[k] else 'NOT met'}; "
              f"{TARGET_SOURCES[k][1]}")  # fmt: skip
    print(f"wrote {reports / 'benchmarks.json'} in {out['bench_seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
