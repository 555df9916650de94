"""Loop shaping at the plant input for the design plant and the worst sampled plant.

:func:`loopshape` breaks the loop at the plant input u (docs/theory.md §1.1;
:func:`dobcert.systems.control.input_loop`) with and without the DOB, for two plants:
the design plant (the loop's actual plant, else the box centre) and the worst sampled
plant, the sample of :func:`~dobcert.references.sampled.plant_samples` whose closed loop
with the DOB has the largest spectral abscissa at (τ_q, τ_v). It reads the classical
margins off each (:func:`dobcert.systems.loopshape.margins`). Sampling is a necessary
condition: the worst *sampled* plant need not be the worst plant of the box.

Examples
--------
>>> import dobcert
>>> r = loopshape(dobcert.examples.paper(), 0.1)
>>> [m.label for m in r.margins][:2]
['actual plant, with DOB', 'actual plant, without DOB']
>>> round(r.margins[0].phase_margin_deg, 2), r.margins[0].stable
(13.58, True)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from dobcert.core.html import html_table
from dobcert.core.serial import jsonable
from dobcert.core.spectra import spectral_abscissa
from dobcert.core.text import format_plant
from dobcert.core.validate import check_positive
from dobcert.model.loop import DOBLoop, PlantPoint
from dobcert.references.sampled import plant_samples
from dobcert.systems.loopshape import LoopMargins, margins, plot_loopshape
from dobcert.systems.realizations import closed_loop

__all__ = ["loopshape", "LoopShape"]


@dataclass(frozen=True, eq=False)
class LoopShape:
    """Result of :func:`loopshape`: margins with and without the DOB for two plants.

    ``margins`` holds, in order, the design plant with and without the DOB, then the
    worst sampled plant with and without it; ``loops`` the matching (label,
    :class:`~dobcert.systems.control.InputLoop`) pairs, which :meth:`plot` draws.
    """

    loop_name: str
    tau_q: float
    tau_v: float
    design_label: str
    design_plant: PlantPoint
    worst_plant: PlantPoint
    worst_abscissa: float
    n_samples: int
    margins: tuple[LoopMargins, ...]
    loops: tuple[tuple[str, Any], ...]

    def to_dict(self) -> dict:
        """The ``dobcert loopshape --json`` object."""
        return jsonable({"loop": self.loop_name, "tau_q": self.tau_q, "tau_v": self.tau_v,
                         "design_plant": {"kind": self.design_label, **self.design_plant.to_dict()},
                         "worst_sampled_plant": {**self.worst_plant.to_dict(), "abscissa": self.worst_abscissa,
                                                 "samples": self.n_samples},
                         "margins": [m.to_dict() for m in self.margins]})

    def plot(self, path: Any = None, *, dpi: int = 100) -> Any:
        """Bode plots of L and |S|, |T| for the four loops; returns the Figure."""
        return plot_loopshape(self.loops, path, dpi=dpi,
                              title=f"{self.loop_name}: loop broken at the plant input, "
                                    f"τ_q = {self.tau_q:g} s, τ_v = {self.tau_v:g} s")

    def __repr__(self) -> str:
        m = self.margins[0]
        return (f"LoopShape({self.loop_name!r}, tau_q={self.tau_q:g}, tau_v={self.tau_v:g}, "
                f"with DOB: GM {m.gain_margin_db:.4g} dB, PM {m.phase_margin_deg:.4g} deg)")

    def _repr_html_(self) -> str:
        rows: list[tuple[str, object]] = [("tau_q (s)", self.tau_q), ("tau_v (s)", self.tau_v),
                                          ("worst sampled plant", format_plant(self.worst_plant.to_dict()))]
        for m in self.margins:
            rows.append((m.label, f"GM {m.gain_margin_db:.4g} dB, PM {m.phase_margin_deg:.4g} deg, "
                                  f"peak |S| {m.peak_s:.4g}, peak |T| {m.peak_t:.4g}"
                                  + ("" if m.stable else " (closed loop unstable)")))
        return html_table(f"loop shape of {self.loop_name}", rows)


def loopshape(loop: DOBLoop, tau_q: float, tau_v: float | None = None, *, n_random: int = 16,
              seed: int = 0) -> LoopShape:
    """Classical margins at the plant input for the design and the worst sampled plant.

    Parameters
    ----------
    loop : DOBLoop
    tau_q : float
        Q-filter time constant (s).
    tau_v : float, optional
        Actuator time constant (s); default τ̄_v.
    n_random, seed : int
        As :func:`~dobcert.references.sampled.plant_samples`.

    Returns
    -------
    LoopShape

    Raises
    ------
    ModelError
        A τ not positive.
    """
    from dobcert.systems.control import input_loop

    tau_q = check_positive("tau_q", tau_q)
    tau_v = check_positive("tau_v", loop.tau_v_max if tau_v is None else tau_v)
    design = loop.point(None)
    design_label = "actual plant" if loop.actual is not None else "box centre"
    samples = plant_samples(loop, n_random, seed)
    alphas = [spectral_abscissa(closed_loop(loop, tau_q, tau_v, p)) for p in samples]
    k = max(range(len(samples)), key=lambda i: alphas[i])
    loops = []
    for name, pt in ((design_label, design), ("worst sampled plant", samples[k])):
        for dob in (True, False):
            label = f"{name}, {'with' if dob else 'without'} DOB"
            loops.append((label, input_loop(loop, pt, tau_q=tau_q, tau_v=tau_v, dob=dob)))
    return LoopShape(loop_name=loop.name, tau_q=tau_q, tau_v=tau_v, design_label=design_label, design_plant=design,
                     worst_plant=samples[k], worst_abscissa=alphas[k], n_samples=len(samples),
                     margins=tuple(margins(lp, label) for label, lp in loops), loops=tuple(loops))
