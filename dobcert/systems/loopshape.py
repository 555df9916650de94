"""Classical margins and loop-shaping plots of the loop broken at the plant input.

:func:`margins` reads the gain and phase margins and their crossover frequencies off the
loop transfer L of :func:`~dobcert.systems.control.input_loop` with python-control's
``stability_margins``, and the peaks of |S| and |T| off a frequency sweep refined around
its largest sample; :func:`plot_loopshape` draws Bode magnitude and phase of L and |S|,
|T| for several loops. Frequencies are in rad/s, magnitudes in dB, phases in degrees.
Margins describe the closed loop only when it is stable, so :class:`LoopMargins` carries
the closed loop's spectral abscissa beside them.

python-control is the optional ``control`` extra and matplotlib the ``plot`` extra.

Examples
--------
>>> import dobcert
>>> from dobcert.systems.control import input_loop
>>> m = margins(input_loop(dobcert.examples.paper(), dob=False), "actual plant, without DOB")
>>> round(m.gain_margin_db, 2), round(m.phase_margin_deg, 2), m.stable   # L = 12 / (s (s + 2) (τ_v s + 1)^2)
(12.73, 24.88, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from dobcert.core.figures import require_matplotlib, save
from dobcert.core.serial import jsonable
from dobcert.core.spectra import spectral_abscissa

__all__ = ["LoopMargins", "margins", "frequency_grid", "plot_loopshape"]


def _finite(x: Any) -> float:
    x = float(x)
    return x if math.isfinite(x) else math.inf


@dataclass(frozen=True)
class LoopMargins:
    """Classical margins of one loop transfer L at the plant input.

    Attributes
    ----------
    label : str
    gain_margin : float
        Gain margin as a ratio (inf when the phase never crosses −180°).
    phase_margin_deg : float
        Phase margin in degrees (inf when |L| never crosses 1).
    phase_crossover, gain_crossover : float
        ω (rad/s) where ∠L = −180° and where |L| = 1 (inf when there is none).
    peak_s, peak_t : float
        max over ω of |S(jω)| and |T(jω)| (on the refined sweep of :func:`margins`).
    peak_s_freq, peak_t_freq : float
        Where they occur (rad/s).
    abscissa : float
        Largest real part of the closed-loop poles; the margins mean something only if < 0.
    """

    label: str
    gain_margin: float
    phase_margin_deg: float
    phase_crossover: float
    gain_crossover: float
    peak_s: float
    peak_s_freq: float
    peak_t: float
    peak_t_freq: float
    abscissa: float

    def __post_init__(self) -> None:
        if not (self.peak_s >= 0 and self.peak_t >= 0):
            raise ValueError(f"peaks must be non-negative, got |S| {self.peak_s}, |T| {self.peak_t}")

    @property
    def stable(self) -> bool:
        return self.abscissa < 0

    @property
    def gain_margin_db(self) -> float:
        return 20 * math.log10(self.gain_margin) if 0 < self.gain_margin < math.inf else self.gain_margin

    def to_dict(self) -> dict:
        return jsonable({"label": self.label, "closed_loop_stable": self.stable, "spectral_abscissa": self.abscissa,
                         "gain_margin": self.gain_margin, "gain_margin_db": self.gain_margin_db,
                         "phase_margin_deg": self.phase_margin_deg, "phase_crossover_rad_s": self.phase_crossover,
                         "gain_crossover_rad_s": self.gain_crossover, "peak_S": self.peak_s,
                         "peak_S_rad_s": self.peak_s_freq, "peak_T": self.peak_t, "peak_T_rad_s": self.peak_t_freq})


def frequency_grid(systems: Sequence[Any], n: int = 2000) -> np.ndarray:
    """Log-spaced ω (rad/s) from 10⁻² × the smallest to 10² × the largest pole/zero magnitude.

    Magnitudes below 10⁻⁶ × the largest count as zero (integrators, and the rounding
    residue of a pole–zero cancellation, which would stretch the axis for nothing).
    """
    mags = np.concatenate([np.abs(np.concatenate([np.atleast_1d(s.poles()), np.atleast_1d(s.zeros())]))
                           for s in systems])
    mags = mags[np.isfinite(mags)]
    mags = mags[mags > 1e-6 * mags.max(initial=0.0)]
    lo, hi = (1e-2, 1e2) if mags.size == 0 else (mags.min() / 100, mags.max() * 100)
    return np.logspace(math.log10(lo), math.log10(hi), n)


def _peak(sys: Any, w: np.ndarray) -> tuple[float, float]:
    """max |sys(jω)| on ``w``, refined by a bounded scalar search in log ω between the argmax's neighbours."""
    from scipy.optimize import minimize_scalar

    mag = np.abs(sys(1j * w))
    k = int(np.argmax(mag))
    a, b = math.log10(w[max(k - 1, 0)]), math.log10(w[min(k + 1, w.size - 1)])
    best = minimize_scalar(lambda x: -abs(sys(1j * 10 ** x)), bounds=(a, b), method="bounded")
    if -best.fun > mag[k]:
        return float(-best.fun), float(10 ** best.x)
    return float(mag[k]), float(w[k])


def margins(lp: Any, label: str) -> LoopMargins:
    """Margins of an :class:`~dobcert.systems.control.InputLoop` (``control.stability_margins``).

    Parameters
    ----------
    lp : InputLoop
    label : str

    Returns
    -------
    LoopMargins
    """
    import control

    gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(lp.L)
    w = frequency_grid([lp.L, lp.S])
    (ps, ws), (pt, wt) = _peak(lp.S, w), _peak(lp.T, w)
    return LoopMargins(label=label, gain_margin=_finite(gm), phase_margin_deg=_finite(pm), phase_crossover=_finite(wpc),
                       gain_crossover=_finite(wgc), peak_s=ps, peak_s_freq=ws, peak_t=pt, peak_t_freq=wt,
                       abscissa=spectral_abscissa(np.asarray(lp.S.A)))


_STYLES = [("tab:blue", "-"), ("tab:blue", "--"), ("tab:red", "-"), ("tab:red", "--")]


def plot_loopshape(loops: Sequence[tuple[str, Any]], path: Any = None, *, title: str = "", dpi: int = 100) -> Any:
    """Bode magnitude (dB) and phase (degrees) of L, and |S|, |T| (dB), against ω (rad/s).

    Parameters
    ----------
    loops : sequence of (label, InputLoop)
    path : str or path-like, optional
        Save there (format from the suffix).
    title : str
    dpi : int

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = require_matplotlib()(figsize=(11.0, 6.5), layout="constrained")
    (ax_m, ax_s), (ax_p, ax_t) = fig.subplots(2, 2, sharex=True)
    w = frequency_grid([lp.L for _, lp in loops] + [lp.S for _, lp in loops])
    for i, (label, lp) in enumerate(loops):
        color, ls = _STYLES[i % len(_STYLES)]
        lw = 2.4 if i < 2 else 1.2  # the first plant's lines stay visible under the second's when they coincide
        L = lp.L(1j * w)
        with np.errstate(divide="ignore"):  # an exact zero is -inf dB, which matplotlib leaves out
            ax_m.semilogx(w, 20 * np.log10(np.abs(L)), color=color, ls=ls, lw=lw, label=label)
            ax_s.semilogx(w, 20 * np.log10(np.abs(lp.S(1j * w))), color=color, ls=ls, lw=lw, label=label)
            ax_t.semilogx(w, 20 * np.log10(np.abs(lp.T(1j * w))), color=color, ls=ls, lw=lw, label=label)
        ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(L))), color=color, ls=ls, lw=lw, label=label)
    ax_m.axhline(0.0, color="0.5", lw=0.8)
    ax_p.axhline(-180.0, color="0.5", lw=0.8)
    for ax, ylabel, name in ((ax_m, "|L(jω)| (dB)", "loop transfer at the plant input"),
                             (ax_p, "∠L(jω) (degrees)", "phase of L"),
                             (ax_s, "|S(jω)| (dB)", "sensitivity S = 1/(1+L)"),
                             (ax_t, "|T(jω)| (dB)", "complementary sensitivity T = L/(1+L)")):
        ax.set_ylabel(ylabel)
        ax.set_title(name, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    for ax in (ax_p, ax_t):
        ax.set_xlabel("frequency ω (rad/s)")
    ax_m.legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title, fontsize=10)
    return save(fig, path, dpi)
