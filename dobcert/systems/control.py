"""python-control in and out: build a loop from transfer functions, export the closed loop.

* :func:`from_control` — a :class:`~dobcert.model.loop.DOBLoop` from python-control
  systems: the nominal model (4), the outer-loop controller (5), the Q-filter of (7)–(8)
  in the normalised variable τ_q s, the unmodeled dynamics (3) in τ_v s, and the plant as
  an :class:`~dobcert.model.transfer.UncertainTF` (interval coefficients, mapped exactly
  onto the normal form (1)–(2); see :mod:`dobcert.model.transfer`);
* :func:`to_control` — the implementable closed loop (1)–(3), (5), (6)–(9) beside the
  nominal closed loop (4)+(5), as a ``control.StateSpace`` with inputs (y_r, d), outputs
  (y, e = y − y_n) and named states;
* :func:`broken_at_input`, :func:`input_loop` — the loop cut open at the plant input u
  (docs/theory.md §1.1) with or without the DOB: the loop transfer L (for classical
  margins, Bode and Nyquist plots) and the sensitivities S = 1/(1+L), T = L/(1+L);
* :func:`simulation_to_control` — a :class:`~dobcert.systems.simulation.SimulationResult`
  as a ``control.TimeResponseData``.

python-control is the optional ``control`` extra; it is imported when these are called.

Examples
--------
>>> import control, dobcert
>>> from dobcert.model.transfer import UncertainTF
>>> s = control.tf("s")
>>> loop = from_control(UncertainTF(num=[[1, 4]], den=[1, [2, 3], 0]), 1 / (s**2 + 3 * s), control.tf(3, 1),
...                     1 / (s + 1) ** 2, 1 / (s + 1) ** 2, tau_max=0.02)
>>> [p.name for p in loop.plant.parameters], loop.plant.F2.tolist()
(['num[0]', 'den[1]'], [[0.0, 0.0], [-3.0, -2.0]])
>>> to_control(loop, tau_q=0.1, tau_v=0.02).output_labels
['y', 'e']
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from dobcert.core.exceptions import ArgumentTypeError, ModelError
from dobcert.core.validate import DC_GAIN_RTOL, check_time_constant
from dobcert.model.controller_tf import companion_realization
from dobcert.model.loop import Controller, DOBLoop, NominalModel, PlantPoint, QFilter, Unmodeled
from dobcert.model.normal_form import nominal_closed_loop
from dobcert.model.transfer import UncertainTF, normal_form
from dobcert.systems.realizations import closed_loop_system, effort_row, without_dob_system

__all__ = ["from_control", "to_control", "simulation_to_control", "siso_coefficients", "companion_realization",
           "broken_at_input", "input_loop", "InputLoop"]


def _control() -> Any:
    try:
        import control
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ModelError("control", "python-control is not installed; pip install 'dobcert[control]'") from exc
    return control


def siso_coefficients(field: str, sys: Any) -> tuple[np.ndarray, np.ndarray]:
    """(num, den), highest power first and leading zeros dropped, of a continuous SISO system.

    Raises
    ------
    ModelError
        Naming ``field``: not a python-control system, not SISO, discrete-time, or zero.
    """
    control = _control()
    if isinstance(sys, (int, float)) and not isinstance(sys, bool):
        sys = control.tf(float(sys), 1.0)
    if not isinstance(sys, control.LTI):
        raise ModelError(field, f"must be a control.TransferFunction or control.StateSpace, got {type(sys).__name__}")
    if sys.ninputs != 1 or sys.noutputs != 1:
        raise ModelError(field, f"must be SISO, got {sys.noutputs} output(s) x {sys.ninputs} input(s)")
    if sys.dt not in (0, None):
        raise ModelError(field, f"must be continuous-time, got dt = {sys.dt}")
    tf = sys if isinstance(sys, control.TransferFunction) else control.ss2tf(sys)
    num, den = (np.trim_zeros(np.atleast_1d(np.asarray(c[0][0], dtype=float)), "f") for c in (tf.num, tf.den))
    if den.size == 0:
        raise ModelError(field, "has a zero denominator")
    if num.size == 0:
        num = np.zeros(1)
    return num, den


def _controller(sys: Any) -> Controller:
    """(5) from C(s) (error feedback u_r = C(s)(y_r − y)) or a 2-input system with inputs (y_r, y)."""
    control = _control()
    if isinstance(sys, control.LTI) and sys.ninputs == 2 and sys.noutputs == 1:
        if sys.dt not in (0, None):
            raise ModelError("controller", f"must be continuous-time, got dt = {sys.dt}")
        ss = control.ss(sys)
        A, B, C, D = (np.asarray(x, dtype=float) for x in (ss.A, ss.B, ss.C, ss.D))
        return Controller(A=A, B=B[:, 0], C=C[0], E=-B[:, 1], D=float(D[0, 0]), H=-float(D[0, 1]))
    if isinstance(sys, control.StateSpace):
        siso_coefficients("controller", sys)   # the checks
        A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
        return Controller(A=A, B=B[:, 0], C=C[0], E=B[:, 0], D=float(D[0, 0]), H=float(D[0, 0]))
    Ac, Bc, Cc, Dc = companion_realization("controller", *siso_coefficients("controller", sys))
    return Controller(A=Ac, B=Bc, C=Cc, E=Bc, D=Dc, H=Dc)


def _qfilter(sys: Any) -> QFilter:
    num, den = siso_coefficients("qfilter", sys)
    num, den = num / den[0], den / den[0]
    q0 = num[-1] / den[-1] if den[-1] != 0 else math.inf
    if not math.isclose(q0, 1.0, rel_tol=1e-12):
        raise ModelError("qfilter", f"Q(0) must be 1 (unity DC gain), got Q(0) = {q0:.6g}; scale the numerator")
    return QFilter(a=den[::-1][:-1], c=num[::-1])


def _unmodeled(sys: Any, tau_max: float) -> Unmodeled:
    control = _control()
    num, den = siso_coefficients("unmodeled", sys)
    if num.size >= den.size:
        raise ModelError("unmodeled", "must be strictly proper in tau_v s (no feedthrough: (3) has u = C v)")
    dc = num[-1] / den[-1] if den[-1] != 0 else math.inf
    if not math.isclose(dc, 1.0, rel_tol=DC_GAIN_RTOL, abs_tol=DC_GAIN_RTOL):
        raise ModelError("unmodeled", f"DC gain must be 1 (Assumption 2: the dynamics are given in the normalised "
                                      f"variable tau_v s with unit DC gain), got {dc:.6g}; fold the gain into the plant")
    if isinstance(sys, control.StateSpace):
        return Unmodeled(A=np.asarray(sys.A, dtype=float), B=np.asarray(sys.B, dtype=float)[:, 0],
                         C=np.asarray(sys.C, dtype=float)[0], tau_max=tau_max)
    A, B, C, _ = companion_realization("unmodeled", num, den)
    return Unmodeled(A=A, B=B, C=C, tau_max=tau_max)


def _nominal(sys: Any) -> NominalModel:
    num, den = siso_coefficients("nominal", sys)
    try:
        nf = normal_form(num, den)
    except ModelError as exc:
        raise ModelError("nominal." + exc.field.split(".", 1)[-1], exc.reason) from exc
    return NominalModel(g=nf["g"], F1=nf["F1"], F2=nf["F2"], G=nf["G"], S=nf["S"])


def from_control(plant: Any, nominal: Any, controller: Any, qfilter: Any, unmodeled: Any, tau_max: float, *,
                 name: str = "python-control loop") -> DOBLoop:
    """A DOB loop from python-control systems (the optional ``control`` extra).

    Parameters
    ----------
    plant : UncertainTF, control.TransferFunction or control.StateSpace
        The uncertain plant (1)–(2); interval coefficients map exactly onto an affine
        normal-form family (:mod:`dobcert.model.transfer`), whose parameters θ are the
        interval coefficients (named ``num[i]``, ``den[i]``). A python-control system is a
        fixed plant.
    nominal : control.TransferFunction or control.StateSpace
        The nominal model (4), strictly proper, minimum phase, same relative degree.
    controller : control system or number
        The outer loop (5): C(s) in error feedback u_r = C(s)(y_r − y), or a system with
        inputs (y_r, y) and output u_r.
    qfilter : control.TransferFunction
        Q in the normalised variable σ = τ_q s, with Q(0) = 1 and relative degree ≥ ν.
    unmodeled : control.TransferFunction or control.StateSpace
        The neglected dynamics (3) in σ = τ_v s, strictly proper with DC gain 1
        (Assumption 2). A StateSpace keeps its own coordinates; a transfer function is
        realised in controllable canonical form.
    tau_max : float
        The bound τ̄_v.
    name : str

    Returns
    -------
    DOBLoop

    Raises
    ------
    ModelError
        Naming the argument: non-SISO, discrete-time or improper systems, Q(0) ≠ 1, a
        DC gain ≠ 1, non-minimum-phase zeros, a relative degree that varies over the box.
    """
    if not isinstance(plant, UncertainTF):
        plant = UncertainTF(*(c.tolist() for c in siso_coefficients("plant", plant)))
    return DOBLoop(plant=plant.to_box(), nominal=_nominal(nominal), controller=_controller(controller),
                   qfilter=_qfilter(qfilter), unmodeled=_unmodeled(unmodeled, tau_max), name=name)


def _labels(prefix: str, blocks: Sequence[tuple[str, int]]) -> list[str]:
    return [f"{prefix}{name}[{i}]" for name, size in blocks for i in range(size)]


def to_control(loop: DOBLoop, plant_point: Mapping | PlantPoint | None = None, *, tau_q: float,
               tau_v: float | None = None) -> Any:
    """The closed loop as a ``control.StateSpace``: inputs (y_r, d), outputs (y, e).

    States are those of :func:`~dobcert.systems.realizations.closed_loop_system` (the
    implementable form (1)–(3), (5), (6)–(9): ``eta, x, z, zb, q, p, v``) followed by the
    nominal closed loop (4)+(5) (``nominal_eta, nominal_x, nominal_z``), which only y_r
    drives. ``e = y − y_n``.

    Parameters
    ----------
    loop : DOBLoop
    plant_point : mapping or PlantPoint, optional
        As :func:`~dobcert.systems.realizations.reduced` takes; default the loop's actual
        plant, else the box centre.
    tau_q : float
    tau_v : float, optional
        Default τ̄_v. Both within the model's time-constant limits
        (:data:`~dobcert.core.validate.MIN_TIME_CONSTANT`, :data:`~dobcert.core.validate.MAX_TIME_CONSTANT`).

    Raises
    ------
    ArgumentTypeError
        If ``loop`` is not a DOBLoop (a string, None, a python-control system).
    ModelError
        Naming ``tau_q`` or ``tau_v`` outside the limits, or a bad plant point.

    Examples
    --------
    >>> import dobcert
    >>> sys = to_control(dobcert.examples.paper(), tau_q=0.1)
    >>> sys.nstates, sys.input_labels, sys.state_labels[:3]
    (10, ['y_r', 'd'], ['x[0]', 'x[1]', 'q[0]'])
    """
    control = _control()
    if not isinstance(loop, DOBLoop):
        raise ArgumentTypeError("loop", f"must be a DOBLoop (dobcert.load, dobcert.examples or from_control), "
                                        f"got {type(loop).__name__}")
    tau_q = check_time_constant("tau_q", tau_q)
    tau_v = check_time_constant("tau_v", loop.tau_v_max if tau_v is None else tau_v)
    A, B, C = closed_loop_system(loop, tau_q, tau_v, plant_point)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):  # a high filter order at an extreme tau
        raise ModelError("tau_q", f"the realization at tau_q = {tau_q:g}, tau_v = {tau_v:g} overflows the float range; "
                                  "choose time constants nearer the loop's own time scales")
    An, Bn, Cn = nominal_closed_loop(loop)
    N, Nn = A.shape[0], An.shape[0]
    Ab = np.block([[A, np.zeros((N, Nn))], [np.zeros((Nn, N)), An]])
    Bb = np.vstack([B, np.hstack([Bn, np.zeros((Nn, 1))])])
    Cb = np.vstack([np.hstack([C, np.zeros((1, Nn))]), np.hstack([C, -Cn])])
    h, nu, l = loop.controller.h, loop.plant.nu, loop.qfilter.order
    states = _labels("", [("eta", h), ("x", nu), ("z", loop.plant.nz), ("zb", loop.nominal.nz),
                          ("q", l), ("p", l), ("v", loop.unmodeled.m)])
    states += _labels("nominal_", [("eta", h), ("x", nu), ("z", loop.nominal.nz)])
    return control.ss(Ab, Bb, Cb, np.zeros((2, 2)), states=states, inputs=["y_r", "d"], outputs=["y", "e"],
                      name=loop.name.replace(".", "_"))


def simulation_to_control(result: Any) -> Any:
    """A :class:`~dobcert.systems.simulation.SimulationResult` as ``control.TimeResponseData``.

    Outputs (y, e), inputs (y_r, d) re-evaluated from the result's signal expressions on
    its time grid. The states are not stored by the simulation and are not included.
    """
    from dobcert.systems.signals import parse_signal

    control = _control()
    t = np.asarray(result.t)
    u = np.vstack([parse_signal(result.reference, "reference")(t), parse_signal(result.disturbance, "disturbance")(t)])
    return control.TimeResponseData(t, np.vstack([result.y, result.error]), inputs=u, output_labels=["y", "e"],
                                    input_labels=["y_r", "d"], title=f"tau_q={result.tau_q:g}, tau_v={result.tau_v:g}")


def broken_at_input(loop: DOBLoop, plant_point: Mapping | PlantPoint | None = None, *, tau_q: float | None = None,
                    tau_v: float | None = None, dob: bool = True) -> Any:
    """The loop cut open at the plant input u, as a ``control.StateSpace`` (docs/theory.md §1.1).

    In both realizations (:func:`~dobcert.systems.realizations.closed_loop_system` with the
    DOB, :func:`~dobcert.systems.realizations.without_dob_system` without) the plant input
    ``u = C_v v + d`` of (1), (3) enters only the plant's x equation, through the d column
    ``b_d`` of B, and the actuator state v is the last block. So ``A = A_o + b_d c_u`` with
    ``c_u = [0 … 0, C_v]``, and the open loop is ``(A_o, B, [C; c_u])``: inputs (y_r, u),
    outputs (y, u_ret = C_v v). Closing ``u = u_ret + d`` gives the closed loop back.

    Parameters
    ----------
    loop : DOBLoop
    plant_point : mapping or PlantPoint, optional
        Default the loop's actual plant, else the box centre.
    tau_q : float
        Q-filter time constant (s); needed with the DOB, ignored without.
    tau_v : float, optional
        Actuator time constant (s); default τ̄_v.
    dob : bool
        With the DOB (6)–(9), or the loop without it (u_v = u_r).

    Returns
    -------
    control.StateSpace
        Inputs ``["y_r", "u"]``, outputs ``["y", "u_ret"]``.

    Raises
    ------
    ModelError
        ``tau_q`` missing with ``dob=True``; a τ not positive; a bad plant point.

    Examples
    --------
    >>> import dobcert
    >>> G = broken_at_input(dobcert.examples.paper(), tau_q=0.1)
    >>> G.input_labels, G.output_labels
    (['y_r', 'u'], ['y', 'u_ret'])
    """
    control = _control()
    tau_v = loop.tau_v_max if tau_v is None else tau_v
    if dob:
        if tau_q is None:
            raise ModelError("tau_q", "is needed for the loop with the DOB (or pass dob=False)")
        A, B, C = closed_loop_system(loop, tau_q, tau_v, plant_point)
    else:
        A, B, C = without_dob_system(loop, tau_v, plant_point)
    c_u = effort_row(loop, A.shape[0])
    A_o = A - np.outer(B[:, 1], c_u)
    return control.ss(A_o, B, np.vstack([C, c_u]), np.zeros((2, 2)), inputs=["y_r", "u"], outputs=["y", "u_ret"])


def input_loop(loop: DOBLoop, plant_point: Mapping | PlantPoint | None = None, *, tau_q: float | None = None,
               tau_v: float | None = None, dob: bool = True) -> "InputLoop":
    """Loop transfer L at the plant input and the sensitivities S = 1/(1+L), T = L/(1+L).

    ``L = −G_{u_ret,u}`` of :func:`broken_at_input` (negative-feedback convention, so that
    python-control's ``stability_margins``, ``bode_plot`` and ``nyquist_plot`` apply as
    usual), ``S = feedback(1, L)``, ``T = feedback(L, 1)``; S is also the closed loop from
    d to u (docs/theory.md §1.1). Same parameters as :func:`broken_at_input`.

    Examples
    --------
    >>> import numpy as np, dobcert
    >>> lp = input_loop(dobcert.examples.paper(), tau_q=0.1)
    >>> w = np.array([0.5, 5.0])
    >>> bool(np.allclose(lp.S(1j * w) + lp.T(1j * w), 1.0))
    True
    """
    control = _control()
    G = broken_at_input(loop, plant_point, tau_q=tau_q, tau_v=tau_v, dob=dob)
    L = -control.ss(G.A, G.B[:, 1:2], G.C[1:2, :], G.D[1:2, 1:2])
    return InputLoop(L=L, S=control.feedback(1, L), T=control.feedback(L, 1), dob=dob)


@dataclass(frozen=True, eq=False)
class InputLoop:
    """L, S and T at the plant input (``control.StateSpace``, SISO); see :func:`input_loop`."""

    L: Any
    S: Any
    T: Any
    dob: bool
