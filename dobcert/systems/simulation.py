"""Time-domain simulation: nominal performance recovery (Joo 2024, Section 5, Figs. 2–6).

Three linear loops are driven by a reference y_r(t) and a disturbance d(t), all from
rest (zero initial state):

* the nominal closed loop (4)+(5) (:func:`~dobcert.systems.realizations.nominal_closed_loop`),
  input y_r — the performance the DOB should recover;
* the real loop without DOB, plant (1)–(2), actuator (3) and controller (5) with
  u_v = u_r (:func:`~dobcert.systems.realizations.without_dob_system`);
* the real loop with DOB, the implementable form (1)–(3), (5), (6)–(9) at given τ_q,
  τ_v and plant point (:func:`~dobcert.systems.realizations.closed_loop_system`).

Each loop is ẋ = A x + B u, y = C x, integrated by :func:`~dobcert.systems.integrator.lsim`
(:mod:`dobcert.systems.integrator`, re-exported here). It is stiff for small τ_q, τ_v, so it
is not integrated by a Runge–Kutta method: on a uniform grid of step h it is discretised
exactly by the matrix exponential of an augmented matrix (Van Loan's trick),

    expm([[A h, B h, 0], [0, 0, I], [0, 0, 0]]) = [[Φ, Γ1, Γ2], [0, I, I], [0, 0, I]],
    x_{k+1} = Φ x_k + Γ1 u_k + Γ2 (u_{k+1} − u_k)          (first-order hold, "foh")
    x_{k+1} = Φ x_k + Γ1 u_k                               (zero-order hold, "zoh")

The
propagation is exact for inputs that are piecewise linear (FOH) or piecewise constant
(ZOH) on the grid, whatever the stiffness; for smooth inputs the error is O(h²) (FOH)
or O(h) (ZOH), which the test-suite checks. A run whose state leaves ``|x| ≤ bound``
is stopped and marked ``diverged``; its samples after the stop are NaN and its error
metrics are inf, so plots and JSON never see overflowed numbers.

The paper's ultimate bound (Theorem 2) says ‖X − X_N‖ ≲ Γ2 γ̄(τ_q, τ_v), with the
error ∝ √τ_q; :func:`tail_error_sweep` measures the tail error over a log-spaced
τ_q sweep and fits its log-log slope (an upper bound need not be tight: the slope is
reported as measured).

Examples
--------
>>> import dobcert
>>> r = simulate(dobcert.examples.paper(), 0.1, t_final=10.0, dt=1e-2)
>>> r.stable, r.diverged, bool(r.max_error_tail < r.max_error_tail_without_dob)
(True, False, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from dobcert.core.exceptions import ModelError
from dobcert.core.serial import jsonable
from dobcert.core.validate import check_positive
from dobcert.model.loop import DOBLoop, PlantPoint, spectral_abscissa
from dobcert.systems.integrator import HOLDS, Trajectory, lsim  # re-exported: the integrator, one module down
from dobcert.systems.realizations import closed_loop_system, effort_row, nominal_closed_loop, without_dob_system
from dobcert.systems.scan import stable_tau_q_intervals  # the one scanner (descriptor form)
from dobcert.systems.signals import Signal, parse_signal

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["simulate", "SimulationResult", "RunOutcome", "lsim", "Trajectory", "tail_error_sweep", "TailSweep",
           "stable_tau_q_intervals", "HOLDS", "TAIL_FRACTION", "PAPER_EXPONENT"]

#: The error metrics' "tail": the last 20 % of the horizon.
TAIL_FRACTION = 0.2
#: Theorem 2 (Joo 2024): ultimate error bound ∝ √τ_q, i.e. log-log slope 1/2.
PAPER_EXPONENT = 0.5



class RunOutcome(str, Enum):
    """What one simulated run did, read off its numbers (:attr:`SimulationResult.outcome`).

    A run of a loop with an eigenvalue in the open right half-plane is never ``BOUNDED``:
    it either left the state bound (``DIVERGED``) or has not yet (``GROWING``: its
    response grows like exp(abscissa · t), the bound is only a matter of horizon).
    """

    DIVERGED = "diverged"  #: the state left ``|x| <= bound`` and the run stopped
    GROWING = "growing"    #: unstable eigenvalues, bound not reached within the horizon
    BOUNDED = "bounded"    #: eigenvalue-stable and within the bound over the horizon

    @classmethod
    def of(cls, stable: bool, diverged: bool) -> "RunOutcome":
        """The outcome of a run from its two facts (diverged wins over everything)."""
        return cls.DIVERGED if diverged else cls.BOUNDED if stable else cls.GROWING


# --------------------------------------------------------------------------- result


def _tail_max(t: np.ndarray, e: np.ndarray) -> float:
    tail = t >= t[-1] * (1.0 - TAIL_FRACTION)
    vals = np.abs(e[tail])
    return math.inf if not np.all(np.isfinite(vals)) else float(vals.max())


def _peak(u: np.ndarray) -> float:
    return math.inf if not np.all(np.isfinite(u)) else float(np.max(np.abs(u), initial=0.0))


def _rms(e: np.ndarray) -> float:
    return math.inf if not np.all(np.isfinite(e)) else float(np.sqrt(np.mean(e ** 2)))


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """One simulation of the DOB loop beside the nominal loop and the loop without DOB.

    Attributes
    ----------
    tau_q, tau_v : float
        Q-filter and unmodeled time constants.
    plant : PlantPoint
        The plant simulated.
    reference, disturbance : str
        The signals' expressions.
    t : ndarray
        Uniform time grid from 0 to the horizon.
    y, y_nominal, y_without_dob : ndarray
        Outputs of the DOB loop, the nominal loop (4)+(5) and the loop without DOB.
    error, error_without_dob : ndarray
        ``y − y_nominal`` and ``y_without_dob − y_nominal``.
    u, u_without_dob : ndarray
        The control effort u = C_v v of (3), the actuator's output that drives the plant
        (the plant input less the disturbance d), with and without the DOB.
    spectral_abscissa, spectral_abscissa_without_dob : float
        Largest real part of the closed-loop eigenvalues.
    diverged, diverged_without_dob : bool
        The run left the state bound and stopped (samples after ``t_stop`` are NaN).
    t_stop : float
        Where the DOB run stopped (the horizon if it did not diverge).
    hold : str
        "foh" or "zoh".

    Properties ``stable``, ``max_error_tail`` (max |e| over the last 20 % of the
    horizon), ``rms_error`` (over the whole horizon) and their ``_without_dob``
    counterparts; the metrics are inf for a diverged run.
    """

    tau_q: float
    tau_v: float
    plant: PlantPoint
    reference: str
    disturbance: str
    t: np.ndarray
    y: np.ndarray
    y_nominal: np.ndarray
    y_without_dob: np.ndarray
    error: np.ndarray
    error_without_dob: np.ndarray
    u: np.ndarray
    u_without_dob: np.ndarray
    spectral_abscissa: float
    spectral_abscissa_without_dob: float
    diverged: bool
    diverged_without_dob: bool
    t_stop: float
    hold: str = "foh"

    @property
    def stable(self) -> bool:
        """The DOB loop's eigenvalues are all in the open left half-plane."""
        return self.spectral_abscissa < 0  # rounding-safe (dobcert.core.spectra)

    @property
    def stable_without_dob(self) -> bool:
        return self.spectral_abscissa_without_dob < 0

    @property
    def outcome(self) -> RunOutcome:
        """Diverged, growing (unstable, bound not yet reached) or bounded: see :class:`RunOutcome`."""
        return RunOutcome.of(self.stable, self.diverged)

    @property
    def outcome_without_dob(self) -> RunOutcome:
        return RunOutcome.of(self.stable_without_dob, self.diverged_without_dob)

    @property
    def max_error_tail(self) -> float:
        """max |y − y_nominal| over the last 20 % of the horizon (inf if diverged)."""
        return _tail_max(self.t, self.error)

    @property
    def rms_error(self) -> float:
        """RMS of y − y_nominal over the whole horizon (inf if diverged)."""
        return _rms(self.error)

    @property
    def u_peak(self) -> float:
        """max |u| over the run (inf if diverged): what an actuator's saturation limit is compared with."""
        return _peak(self.u)

    @property
    def u_peak_without_dob(self) -> float:
        return _peak(self.u_without_dob)

    @property
    def max_error_tail_without_dob(self) -> float:
        return _tail_max(self.t, self.error_without_dob)

    @property
    def rms_error_without_dob(self) -> float:
        return _rms(self.error_without_dob)

    def to_dict(self) -> dict:
        """The run's numbers, JSON-ready (inf is written "inf"); the loop without DOB under ``without_dob``."""
        return jsonable({"tau_q": self.tau_q, "tau_v": self.tau_v, "stable": self.stable,
                         "spectral_abscissa": self.spectral_abscissa, "diverged": self.diverged,
                         "outcome": self.outcome.value,
                         "t_stop": self.t_stop, "max_error_tail": self.max_error_tail, "rms_error": self.rms_error,
                         "u_peak": self.u_peak,
                         "without_dob": {"tau_v": self.tau_v, "stable": self.stable_without_dob,
                                         "spectral_abscissa": self.spectral_abscissa_without_dob,
                                         "diverged": self.diverged_without_dob,
                                         "outcome": self.outcome_without_dob.value,
                                         "max_error_tail": self.max_error_tail_without_dob,
                                         "rms_error": self.rms_error_without_dob,
                                         "u_peak": self.u_peak_without_dob}})

    def _repr_html_(self) -> str:
        """Jupyter's view: the run's verdict, errors and control effort, beside the loop without DOB."""
        from dobcert.core.html import html_table

        return html_table(f"simulation: y_r = {self.reference}, d = {self.disturbance}", [
            ("tau_q, tau_v (s)", (self.tau_q, self.tau_v)), ("outcome", self.outcome.value),
            ("max Re(eig) (1/s)", self.spectral_abscissa), ("max |e| over the tail", self.max_error_tail),
            ("rms e", self.rms_error), ("max |u|", self.u_peak),
            ("without DOB: outcome, max |e| tail, max |u|", f"{self.outcome_without_dob.value}, "
             f"{self.max_error_tail_without_dob:.6g}, {self.u_peak_without_dob:.6g}")])

    def __repr__(self) -> str:
        state = self.outcome.value
        return (f"SimulationResult(tau_q={self.tau_q:g}, tau_v={self.tau_v:g}, {state}, "
                f"max_error_tail={self.max_error_tail:.4g}, t=[0, {self.t[-1]:g}] in {self.t.size} steps)")

    def plot(self, ax: Axes | None = None, panel: str = "errors") -> Figure:
        """One panel ("errors" or "outputs") of :func:`dobcert.systems.plots.plot_simulation`; returns the Figure."""
        from dobcert.systems.plots import plot_simulation

        return plot_simulation([self], panels=(panel,), ax=ax)

    def to_control(self) -> Any:
        """The run as ``control.TimeResponseData``: outputs (y, e), inputs (y_r, d) (needs python-control).

        See :func:`dobcert.systems.control.simulation_to_control`.
        """
        from dobcert.systems.control import simulation_to_control

        return simulation_to_control(self)


#: Default cap on the grid steps of one run (t_final / dt); ``max_steps`` raises it.
MAX_STEPS = 2_000_000
#: Cap on the memory one :func:`simulate` call may allocate for its trajectories (bytes).
MAX_BYTES = 1 << 30
#: Largest closed-loop entry simulated; beyond it (τ_q or τ_v far too small) the
#: discretisation overflows, since entries grow like 1/τ_q^(l+ν).
MAX_ENTRY = 1e150


def _check_size(steps: int, states: int, max_steps: int, max_bytes: float) -> None:
    """Refuse a grid that exceeds ``max_steps`` or :data:`MAX_BYTES`, saying how to raise the cap."""
    if steps > max_steps:
        raise ModelError("t_final", f"t_final/dt = {steps:.3g} steps exceeds the cap of {max_steps} "
                                    "(max_steps); use a larger dt, a shorter t_final, or raise the cap with "
                                    "max_steps= (CLI: --max-steps N)")
    need = 8 * (steps + 1) * (states + 8)  # X of each loop, t, r, d, outputs and errors
    if need > max_bytes:
        raise ModelError("t_final", f"{steps} steps x {states} states need about {need / 2**30:.3g} GiB, more "
                                    f"than the {max_bytes / 2**30:g} GiB cap (max_bytes); use a larger dt, a shorter "
                                    "t_final, or raise the cap with max_bytes= (CLI: --max-memory GIB)")


def _signal(value: str | Signal, field: str) -> Signal:
    return value if isinstance(value, Signal) else parse_signal(value, field)


def simulate(loop: DOBLoop, tau_q: float, tau_v: float | None = None, *,
             reference: str | Signal = "tanh", disturbance: str | Signal = "1+0.5sin",
             plant: Mapping | PlantPoint | None = None, t_final: float = 20.0, dt: float = 1e-3,
             hold: str = "foh", bound: float = 1e6, max_steps: int = MAX_STEPS,
             max_bytes: float = MAX_BYTES) -> SimulationResult:
    """Simulate the DOB loop, the nominal loop and the loop without DOB from rest.

    Parameters
    ----------
    loop : DOBLoop
    tau_q : float
        Q-filter time constant.
    tau_v : float, optional
        Unmodeled time constant; default τ̄_v (``loop.tau_v_max``).
    reference, disturbance : str or Signal
        Presets (``tanh``, ``1+0.5sin``, ``0.5sin``, ``step``, ``zero``) or expressions
        in t (:func:`~dobcert.systems.signals.parse_signal`). Defaults: the paper's Fig. 2.
    plant : mapping or PlantPoint, optional
        Plant point; default the loop's actual plant (box centre if none).
    t_final, dt : float
        Horizon and grid step (s). The default 20 s shows three periods of sin t.
    hold : {"foh", "zoh"}
        Input interpolation for the exact discretisation.
    bound : float
        A run whose state exceeds it in magnitude is stopped and marked diverged.
    max_steps : int
        Cap on t_final/dt (default :data:`MAX_STEPS`).
    max_bytes : float
        Cap on the memory of the trajectories (default :data:`MAX_BYTES`, 1 GiB).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ModelError
        Bad τ, horizon, step, hold or plant point; a grid over the caps; a τ so small
        that the closed loop's entries exceed :data:`MAX_ENTRY`.
    SignalError
        Bad reference or disturbance.

    Examples
    --------
    >>> import dobcert
    >>> r = simulate(dobcert.examples.paper(), 0.05, disturbance="0.5sin", t_final=60.0, dt=1e-2)
    >>> r.stable, r.diverged, r.max_error_tail     # Joo 2024, Fig. 4: τ_q = 0.05 is unstable
    (False, True, inf)
    """
    tau_v = loop.tau_v_max if tau_v is None else tau_v
    t_final, dt = check_positive("t_final", t_final), check_positive("dt", dt)
    ratio = t_final / dt
    if not ratio < 1e18:
        raise ModelError("t_final", f"t_final/dt = {ratio:.3g} steps exceeds the cap of {max_steps} (max_steps); "
                                    "use a larger dt or raise the cap (CLI: --max-steps N)")
    steps = int(round(ratio))
    if steps < 10:
        raise ModelError("dt", f"must be at most t_final/10 = {t_final / 10:g}, got {dt:g}")
    pt = loop.point(plant)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # checked just below
        A, B, C = closed_loop_system(loop, tau_q, tau_v, pt)
        Aw, Bw, Cw = without_dob_system(loop, tau_v, pt)
    An, Bn, Cn = nominal_closed_loop(loop)
    for name, value, mat in (("tau_v", tau_v, Aw), ("tau_q", tau_q, A)):
        if not (np.all(np.isfinite(mat)) and np.max(np.abs(mat), initial=0.0) <= MAX_ENTRY):
            raise ModelError(name, f"{value!r} is too small to simulate: the closed loop's entries grow like "
                                   f"1/tau^(l+nu) and exceed {MAX_ENTRY:g}")
    _check_size(steps, A.shape[0] + Aw.shape[0] + An.shape[0], max_steps, max_bytes)
    t = np.linspace(0.0, steps * dt, steps + 1)
    ref, dist = _signal(reference, "reference"), _signal(disturbance, "disturbance")
    r, d = ref(t), dist(t)
    V = np.column_stack([r, d])
    dob = lsim(A, B, np.vstack([C, effort_row(loop, A.shape[0])]), V, dt, hold=hold, bound=bound)
    wo = lsim(Aw, Bw, np.vstack([Cw, effort_row(loop, Aw.shape[0])]), V, dt, hold=hold, bound=bound)
    nom = lsim(An, Bn, Cn, r[:, None], dt, hold=hold, bound=bound)
    err, err_wo = dob.y - nom.y, wo.y - nom.y
    for a in (t, err, err_wo):
        a.setflags(write=False)
    return SimulationResult(tau_q=float(tau_q), tau_v=float(tau_v), plant=pt, reference=ref.expression,
                            disturbance=dist.expression, t=t, y=dob.y, y_nominal=nom.y, y_without_dob=wo.y,
                            error=err, error_without_dob=err_wo, u=dob.outputs[:, 1], u_without_dob=wo.outputs[:, 1],
                            spectral_abscissa=spectral_abscissa(A),
                            spectral_abscissa_without_dob=spectral_abscissa(Aw), diverged=dob.diverged,
                            diverged_without_dob=wo.diverged, t_stop=dob.t_stop, hold=hold)


# --------------------------------------------------------------------------- stable range and sweep


@dataclass(frozen=True, eq=False)
class TailSweep:
    """Tail error over a log-spaced τ_q sweep and its log-log fit ``e ≈ C τ_q^slope``.

    Attributes
    ----------
    tau_q, max_error_tail, spectral_abscissa : ndarray
        One entry per run.
    slope, log_intercept : float
        Least-squares fit of ``log e = log_intercept + slope · log τ_q``.
    tau_v : float
    stable_interval : (float, float)
        The eigenvalue-stable τ_q interval the sweep was placed in.
    paper_exponent : float
        0.5: Theorem 2's ultimate bound ∝ √τ_q (an upper bound; the measured slope may differ).
    """

    tau_q: np.ndarray
    max_error_tail: np.ndarray
    spectral_abscissa: np.ndarray
    slope: float
    log_intercept: float
    tau_v: float
    stable_interval: tuple
    paper_exponent: float = PAPER_EXPONENT

    def to_dict(self) -> dict:
        """JSON-ready: the sweep points and the fit."""
        return jsonable({"tau_q": self.tau_q, "max_error_tail": self.max_error_tail,
                         "spectral_abscissa": self.spectral_abscissa, "slope": self.slope,
                         "log_intercept": self.log_intercept, "tau_v": self.tau_v,
                         "stable_interval": list(self.stable_interval), "paper_exponent": self.paper_exponent})

    def __repr__(self) -> str:
        return (f"TailSweep(tau_v={self.tau_v:g}, tau_q=[{self.tau_q[0]:.4g}, {self.tau_q[-1]:.4g}] x {self.tau_q.size}, "
                f"slope={self.slope:.3f}, paper_exponent={self.paper_exponent:g})")

    def plot(self, ax: Axes | None = None) -> Figure:
        """Log-log tail error against τ_q with the fit and a √τ_q line; returns the Figure."""
        from dobcert.systems.plots import plot_sweep

        return plot_sweep(self, ax=ax)


def tail_error_sweep(loop: DOBLoop, tau_v: float | None = None, *, tau_q_range: tuple | None = None,
                     n: int = 9, **kwargs: Any) -> TailSweep:
    """Measure ``max_error_tail`` over a log-spaced τ_q sweep and fit its log-log slope.

    Parameters
    ----------
    loop : DOBLoop
    tau_v : float, optional
        Default τ̄_v.
    tau_q_range : (float, float), optional
        Ends of the sweep. Default: from 1.5 × the lower end of the widest stable
        interval (:func:`stable_tau_q_intervals`) to 4 × that value, capped at the
        interval's upper end — close enough to the floor to see the trend, far enough
        for transients to decay within the horizon.
    n : int
        Number of τ_q (≥ 3).
    **kwargs
        Passed to :func:`simulate` (reference, disturbance, plant, t_final, dt, hold).

    Returns
    -------
    TailSweep

    Raises
    ------
    ModelError
        If the range leaves the stable interval, no stable interval exists, or a run diverges.

    Examples
    --------
    >>> import dobcert
    >>> s = tail_error_sweep(dobcert.examples.paper(), n=3, t_final=20.0, dt=1e-2)
    >>> 0.5 < s.slope < 1.2
    True
    """
    if int(n) < 3:
        raise ModelError("n", f"a slope needs at least 3 sweep points, got {n}")
    tau_v = loop.tau_v_max if tau_v is None else tau_v
    intervals = stable_tau_q_intervals(loop, tau_v, kwargs.get("plant"))
    if not intervals:
        raise ModelError("tau_q", f"no eigenvalue-stable tau_q in [1e-3, 10] at tau_v = {tau_v:g}")
    a, b = max(intervals, key=lambda ab: math.log(ab[1] / ab[0]))
    if tau_q_range is None:
        lo = 1.5 * a
        tau_q_range = (lo, min(4.0 * lo, b))
    lo, hi = sorted(float(x) for x in tau_q_range)
    if not (a < lo and hi < b) or lo <= 0:
        raise ModelError("tau_q", f"sweep [{lo:g}, {hi:g}] must lie inside the stable interval ({a:.4g}, {b:.4g})")
    taus = np.geomspace(lo, hi, int(n))
    runs = [simulate(loop, tq, tau_v, **kwargs) for tq in taus]
    if any(r.diverged for r in runs):
        raise ModelError("tau_q", "a sweep run diverged although its eigenvalues are stable; raise the bound")
    errs = np.array([r.max_error_tail for r in runs])
    slope, icpt = np.polyfit(np.log(taus), np.log(errs), 1)
    return TailSweep(tau_q=taus, max_error_tail=errs, spectral_abscissa=np.array([r.spectral_abscissa for r in runs]),
                     slope=float(slope), log_intercept=float(icpt), tau_v=float(tau_v), stable_interval=(a, b))
