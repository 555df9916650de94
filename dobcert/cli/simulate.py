"""``dobcert simulate``: time-domain performance recovery (Joo 2024, Section 5, Figs. 2–6).

``dobcert simulate [CONFIG] --tau-q T [T ...] [--tau-v X [X ...]] [--reference R]
[--disturbance D] [--t-final S] [--json] [--plot FILE]`` simulates the DOB loop at every
(τ_q, τ_v) beside the nominal loop (4)+(5) and the loop without DOB, and reports for each
run its eigenvalue stability, whether the simulation diverged, the error to the
nominal output (max |e| over the last 20 % of the horizon, RMS over all of it) and the
peak control effort max |u| (u = C_v v, the actuator's output; ``u_peak`` in JSON). The
figure has a panel of u under the outputs and errors.

``--figure 2|3|4|5|6`` fills in the paper's settings (explicit options override them):

* 2 (and 3): τ_v = 0.02, y_r = tanh t, d = 1 + 0.5 sin t, τ_q = 0.1, 0.2, 0.3;
* 4 (and 5): the same with d = 0.5 sin t and τ_q = 0.05, 0.06, 0.12;
* 6: d = 0.5 sin t, τ_q = 0.01 (as printed), τ_v = 0.04, 0.035, 0.03; errors only.

``--sweep`` measures the tail error over a log-spaced τ_q sweep inside the eigenvalue-
stable range (or between the two ``--tau-q`` given), fits the log-log slope and prints
it beside Theorem 2's ultimate bound ∝ √τ_q.

Examples
--------
>>> from dobcert.cli import main
>>> main(["simulate", "--figure", "2", "--t-final", "10", "--dt", "0.01"])  # doctest: +ELLIPSIS
DOB loop, y_r = tanh(t), d = 1 + 0.5*sin(t), ...
...
0
"""

from __future__ import annotations

import math

from dobcert.cli.common import (
    add_config_argument,
    check_output,
    load_loop,
    output_errors,
    positive_float,
    positive_int,
    print_json,
)
from dobcert.core.exceptions import ModelError
from dobcert.core.text import format_plant
from dobcert.systems.simulation import (
    HOLDS,
    MAX_BYTES,
    MAX_STEPS,
    PAPER_EXPONENT,
    RunOutcome,
    simulate,
    stable_tau_q_intervals,
    tail_error_sweep,
)

HELP = "simulate the DOB loop against the nominal loop and the loop without DOB (Figs. 2-6)"

#: The paper's figure settings (Joo 2024, Section 5 and the captions of Figs. 2–6).
FIGURES = {
    2: {"tau_q": [0.1, 0.2, 0.3], "tau_v": [0.02], "reference": "tanh", "disturbance": "1+0.5sin",
        "panels": ("outputs", "errors", "effort")},
    4: {"tau_q": [0.05, 0.06, 0.12], "tau_v": [0.02], "reference": "tanh", "disturbance": "0.5sin",
        "panels": ("outputs", "errors", "effort")},
    6: {"tau_q": [0.01], "tau_v": [0.04, 0.035, 0.03], "reference": "tanh", "disturbance": "0.5sin",
        "panels": ("errors", "effort")},
}
FIGURES[3], FIGURES[5] = FIGURES[2], FIGURES[4]  # the error figures of the same runs
DEFAULTS = {"reference": "tanh", "disturbance": "1+0.5sin", "panels": ("outputs", "errors", "effort")}


def add_arguments(parser) -> None:
    add_config_argument(parser)
    parser.add_argument("--tau-q", type=positive_float, nargs="+", metavar="T",
                        help="Q-filter time constant(s); with --sweep, the two ends of the sweep")
    parser.add_argument("--tau-v", type=positive_float, nargs="+", metavar="X",
                        help="unmodeled time constant(s) (default: the loop's tau_max); runs are all (tau_q, tau_v) pairs")
    parser.add_argument("--reference", metavar="R", help="y_r: tanh, 1+0.5sin, 0.5sin, step, zero, or an "
                                                         "expression in t such as '1 - exp(-t)' (default tanh)")
    parser.add_argument("--disturbance", metavar="D", help="d: a preset or an expression in t (default 1+0.5sin)")
    parser.add_argument("--plant", action="append", default=[], metavar="KEY=V[,V...]",
                        help="plant point, e.g. --plant g=1 --plant F2=0,-3, or in the loop's parameter names "
                             "(--plant 'num[0]=1.25'; see dobcert check) (default: the actual plant)")
    parser.add_argument("--t-final", type=positive_float, default=20.0, metavar="S", help="horizon in seconds (default 20)")
    parser.add_argument("--dt", type=positive_float, default=1e-3, help="grid step (default 0.001)")
    parser.add_argument("--max-steps", type=positive_int, default=MAX_STEPS, metavar="N",
                        help=f"cap on t-final/dt per run (default {MAX_STEPS})")
    parser.add_argument("--max-memory", type=positive_float, default=MAX_BYTES / 2**30, metavar="GIB",
                        help="cap on the memory of one run's trajectories in GiB (default 1)")
    parser.add_argument("--hold", choices=HOLDS, default="foh", help="input hold of the exact discretisation")
    parser.add_argument("--noise", type=float, default=0.0, metavar="N",
                        help="white measurement noise on the measured output: standard deviation of its samples "
                             "(default 0)")
    parser.add_argument("--noise-seed", type=int, default=0, metavar="S", help="seed of the noise (default 0)")
    parser.add_argument("--figure", type=int, choices=sorted(FIGURES), help="use the settings of the paper's Fig. N")
    parser.add_argument("--sweep", action="store_true", help="fit the tail error's log-log slope in tau_q")
    parser.add_argument("--sweep-points", type=positive_int, default=9, metavar="N", help="tau_q values in the sweep (default 9)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="FILE", help="save a figure (needs the 'plot' extra: matplotlib)")


#: simulate()'s keyword -> the flag that sets it, for error messages.
_FLAGS = {"tau_q": "--tau-q", "tau_v": "--tau-v", "t_final": "--t-final", "dt": "--dt", "hold": "--hold",
          "reference": "--reference", "disturbance": "--disturbance", "noise": "--noise"}


def _plant(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, sep, val = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ModelError("--plant", f"expected KEY=VALUE such as g=1 or F2=0,-3, got {item!r}")
        try:
            nums = [float(v) for v in val.split(",") if v.strip()]
        except ValueError:
            raise ModelError("--plant", f"{key}: values must be numbers separated by commas, got {val!r}") from None
        # F1, F2, G are vectors; g and a parameter name (num[0], F2[1], as `dobcert check` lists it) are numbers
        out[key] = nums if key in ("F1", "F2", "G") or len(nums) != 1 else nums[0]
    return out


def _settings(args, loop) -> dict:
    fig = FIGURES.get(args.figure, {})
    pick = lambda key, default: getattr(args, key) if getattr(args, key) is not None else fig.get(key, default)
    return {"tau_q": pick("tau_q", None), "tau_v": pick("tau_v", [loop.tau_v_max]),
            "reference": pick("reference", DEFAULTS["reference"]),
            "disturbance": pick("disturbance", DEFAULTS["disturbance"]),
            "panels": fig.get("panels", DEFAULTS["panels"])}


def run_label(outcome: RunOutcome, t_stop: float) -> str:
    """The "simulation" column: what the run did, never "bounded" for an unstable loop (:class:`RunOutcome`).

    Examples
    --------
    >>> run_label(RunOutcome.GROWING, 20.0), run_label(RunOutcome.DIVERGED, 4.21)
    ('growing (unstable)', 'diverged at t = 4.21 s')
    """
    if outcome is RunOutcome.DIVERGED:
        return f"diverged at t = {t_stop:.3g} s"
    return "growing (unstable)" if outcome is RunOutcome.GROWING else "bounded"


def _fmt(x) -> str:
    """A number for the table; to_dict() values already spell non-finite numbers ("inf")."""
    if isinstance(x, str):
        return x
    return "inf" if math.isinf(x) else f"{x:.4g}"


def _intervals_text(iv) -> str:
    return " U ".join(f"({a:.4g}, {b:.4g}{']' if b >= 10 else ')'}" for a, b in iv) or "none in [0.001, 10]"


def _run_sweep(args, loop, s, plant) -> int:
    if len(s["tau_v"]) != 1:
        raise ModelError("--tau-v", "a sweep takes one tau_v")
    if s["tau_q"] is not None and len(s["tau_q"]) != 2:
        raise ModelError("--tau-q", "with --sweep give the two ends of the sweep, e.g. --tau-q 0.08 0.3")
    check_output("--plot", args.plot, figure=True)
    sw = tail_error_sweep(loop, s["tau_v"][0], tau_q_range=s["tau_q"], n=args.sweep_points,
                          reference=s["reference"], disturbance=s["disturbance"], plant=plant,
                          t_final=args.t_final, dt=args.dt, hold=args.hold, max_steps=args.max_steps,
                          max_bytes=args.max_memory * 2**30)
    if args.plot:
        from dobcert.systems.plots import plot_sweep
        with output_errors("--plot", args.plot):
            plot_sweep(sw, args.plot)
    if args.json:
        print_json({"sweep": sw.to_dict()})
        return 0
    a, b = sw.stable_interval
    print(f"tail-error sweep, tau_v = {sw.tau_v:g} s, eigenvalue-stable tau_q in {_intervals_text([(a, b)])} s")
    print(f"{'tau_q (s)':>10} {'max Re(eig) (1/s)':>18} {'max|e| tail':>12}")
    for tq, al, e in zip(sw.tau_q, sw.spectral_abscissa, sw.max_error_tail):
        print(f"{tq:>10.4g} {al:>18.4g} {e:>12.4g}")
    print(f"fitted log-log slope: {sw.slope:.3f}  (tail error ~ tau_q^{sw.slope:.3f} over "
          f"[{sw.tau_q[0]:.4g}, {sw.tau_q[-1]:.4g}])")
    print(f"paper (Theorem 2): ultimate bound ~ sqrt(tau_q), slope {PAPER_EXPONENT:g} -- an upper bound, "
          "not a prediction of the slope")
    return 0


def run(args) -> int:
    loop = load_loop(args)
    s = _settings(args, loop)
    plant = _plant(args.plant)
    if args.sweep:
        return _run_sweep(args, loop, s, plant)
    if not s["tau_q"]:
        raise ModelError("--tau-q", "give at least one tau_q (or --figure 2|4|6, or --sweep)")
    check_output("--plot", args.plot, figure=True)  # fail before simulating, with one line
    try:
        results = [simulate(loop, tq, tv, reference=s["reference"], disturbance=s["disturbance"], plant=plant,
                            t_final=args.t_final, dt=args.dt, hold=args.hold, max_steps=args.max_steps,
                            max_bytes=args.max_memory * 2**30, noise=args.noise, seed=args.noise_seed)
                   for tv in s["tau_v"] for tq in s["tau_q"]]
    except ModelError as exc:  # name the flag, not the keyword
        raise ModelError(_FLAGS.get(exc.field, exc.field), exc.reason) from exc
    stable_iv = {tv: stable_tau_q_intervals(loop, tv, plant) for tv in s["tau_v"]}
    if args.plot:
        from dobcert.systems.plots import plot_simulation
        with output_errors("--plot", args.plot):
            plot_simulation(results, args.plot, panels=s["panels"])
    first = results[0]
    wo = {tv: next(r for r in results if r.tau_v == tv).to_dict()["without_dob"] for tv in s["tau_v"]}
    if args.json:
        print_json({"settings": {"reference": first.reference, "disturbance": first.disturbance,
                                 "plant": first.plant.to_dict(), "t_final": float(first.t[-1]), "dt": args.dt,
                                 "hold": args.hold, "figure": args.figure},
                    "runs": [r.to_dict() for r in results],
                    "without_dob": wo[s["tau_v"][0]],            # at the first tau_v
                    "without_dob_per_tau_v": list(wo.values()),
                    "stable_tau_q": [{"tau_v": tv, "intervals": [list(i) for i in iv]} for tv, iv in stable_iv.items()]})
        return 0
    print(f"DOB loop, y_r = {first.reference}, d = {first.disturbance}, plant {format_plant(first.plant.to_dict())}, "
          f"horizon {first.t[-1]:g} s, dt {args.dt:g} s ({args.hold})")
    print(f"{'tau_q (s)':>9} {'tau_v (s)':>9} {'eig':>9} {'max Re(eig) (1/s)':>18} {'simulation':>22} "
          f"{'max|e| tail':>12} {'rms e':>10} {'max|u|':>10}")
    for r in results:
        print(f"{r.tau_q:>9.4g} {r.tau_v:>9.4g} {'stable' if r.stable else 'UNSTABLE':>9} {r.spectral_abscissa:>18.4g} "
              f"{run_label(r.outcome, r.t_stop):>22} {_fmt(r.max_error_tail):>12} {_fmt(r.rms_error):>10} "
              f"{_fmt(r.u_peak):>10}")
    for tv, w in wo.items():
        state = ("stable" if w["stable"] else "UNSTABLE") + ("" if w["stable"] and not w["diverged"] else
                                                             f", {RunOutcome(w['outcome']).value}")
        print(f"without DOB (tau_v = {tv:g} s): {state}, max|e| tail {_fmt(w['max_error_tail'])}, "
              f"rms e {_fmt(w['rms_error'])}, max|u| {_fmt(w['u_peak'])}")
    for tv, iv in stable_iv.items():
        print(f"eigenvalue-stable tau_q at tau_v = {tv:g} s: {_intervals_text(iv)} s")
    if args.plot:
        print(f"figure written to {args.plot}")
    return 0
