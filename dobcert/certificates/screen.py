"""Whether a box partition of a τ_q cell can pay: the worst plant's own cell, solved first.

A partition (:class:`dobcert.certificates.partition.PartitionCertifier`) certifies a cell
only if every leaf does, and the leaf that holds the worst plant θ* is certified only if
the cell is certified for θ* alone: a Lyapunov function that proves the condition over a
sub-box proves it at each of its points (constant parameters, Assumption 1). So when the
cell cannot be certified for a tiny box about θ*, no partition within the budget can
certify it either: the conservatism is in (τ_q, τ_v), which only narrower τ_q cells
reduce. :class:`WorstPlantScreen` solves that tiny box first (one vertex program of
a few milliseconds to seconds, against up to 2 ``max_boxes`` − 1 solves of the whole
plan for a partition), with θ* from the worst-case search at the cell's two ends
(:func:`dobcert.references.worst_case.worst_case_finder`).

A screen can only skip a partition, never certify: soundness is untouched. It loses
completeness only where the tiny box fails numerically while a larger sub-box holding it
would pass, which the solver plan would have to get wrong on the smaller program.

Examples
--------
>>> import dobcert
>>> screen = WorstPlantScreen(dobcert.examples.gap(), "pdlf")
>>> answer = screen((1e-3, 1.1e-3))     # the gap example's cell that needs a partition
>>> answer.pays, answer.status.value
(True, 'certified')
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

from dobcert.certificates.certifier import Certifier, CertifyOptions
from dobcert.certificates.subbox import narrowed_loop
from dobcert.lmi.status import CellStatus
from dobcert.model.loop import DOBLoop

__all__ = ["ScreenAnswer", "WorstPlantScreen", "point_box"]

#: Half-width of the box about θ*, relative to each parameter's range.
POINT_WIDTH = 1e-6


@dataclass(frozen=True)
class ScreenAnswer:
    """One screen: the worst plant found, its own cell's status, and whether to partition."""

    pays: bool
    plant: dict = field(default_factory=dict)
    tau_q: float = 0.0
    abscissa: float = 0.0
    status: CellStatus = CellStatus.INCONCLUSIVE
    time: float = 0.0

    def to_dict(self) -> dict:
        from dobcert.core.serial import jsonable

        return jsonable({"pays": self.pays, "plant": self.plant, "tau_q": self.tau_q, "abscissa": self.abscissa,
                         "status": self.status.value, "time": self.time})

    def __repr__(self) -> str:
        return f"ScreenAnswer(pays={self.pays}, status={self.status.value}, tau_q={self.tau_q:g}, abscissa={self.abscissa:.3g})"


def point_box(loop: DOBLoop, theta: Sequence[float], width: float = POINT_WIDTH) -> dict[str, tuple[float, float]]:
    """A box of relative half-width ``width`` about ``theta`` (the loop's parameters, in order),
    inside the loop's box and of positive width in every parameter."""
    box = {}
    for p, v in zip(loop.plant.parameters, theta):
        lo, hi, e = float(p.lo), float(p.hi), width * (float(p.hi) - float(p.lo))
        a, b = max(lo, float(v) - e), min(hi, float(v) + e)
        if b - a < e:  # θ* at an end of the range: the box lies on the inside
            a, b = (lo, lo + 2 * e) if a == lo else (hi - 2 * e, hi)
        box[p.name] = (a, b)
    return box


class WorstPlantScreen:
    """The screen of the module docstring: ``screen(tau_q, tau_v_max) -> ScreenAnswer``.

    Parameters
    ----------
    loop : DOBLoop
    method : {"pdlf", "common"}
        The structure the partition would use.
    options : CertifyOptions, optional
        The partition's options (the tiny box runs the same plan).
    find : callable, optional
        ``find(tau_q) -> Witness``; default the worst-case search of the loop, built on first use.
    """

    def __init__(self, loop: DOBLoop, method: str = "pdlf", options: CertifyOptions | None = None,
                 find: Callable | None = None) -> None:
        self.loop, self.method, self.options = loop, method, options or CertifyOptions()
        self._find = find
        self._finders: dict[float, Callable] = {}

    def _worst(self, tau_q: float, tau_v_max: float):
        if self._find is not None:
            return self._find(tau_q)
        if tau_v_max not in self._finders:
            from dobcert.references.worst_case import worst_case_finder

            self._finders[tau_v_max] = worst_case_finder(self.loop, tau_v_max=tau_v_max)
        return self._finders[tau_v_max](tau_q)

    def __call__(self, tau_q: Sequence[float], tau_v_max: float | None = None) -> ScreenAnswer:
        t0 = time.perf_counter()
        tv = self.loop.tau_v_max if tau_v_max is None else float(tau_v_max)
        a, b = float(tau_q[0]), float(tau_q[1])
        w = max((self._worst(t, tv) for t in (a, b)), key=lambda x: x.abscissa)
        theta = [float(v) for v in self.loop.plant.theta(self.loop.point(w.plant))]
        small = narrowed_loop(self.loop, point_box(self.loop, theta))
        cert = Certifier(small, self.method, options=self.options).certify((a, b), tv)
        ok = cert.status is CellStatus.CERTIFIED
        return ScreenAnswer(ok, dict(w.plant), float(w.tau_q), float(w.abscissa), cert.status, time.perf_counter() - t0)
