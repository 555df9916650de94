"""Answers in words: what a run found and what to try next, from its result objects.

Every sentence here is read off numbers the result already holds (a witness, a
certified set, a sampled set, a checked margin); nothing is recomputed. The detail a
control engineer does not need to read an answer (solver formulation, the curvature
deficit of the multiconvexity check) stays under ``-v`` and in ``--json``.

Examples
--------
>>> from dobcert.references.sampled import Witness
>>> w = Witness(0.01, 0.01316, {"g": 4.0, "F1": [], "F2": [0.0, -2.0], "G": []}, 13.1596)
>>> format_witness(w)
'g = 4, F2 = [0, -2] at tau_q = 0.01 s, tau_v = 0.01316 s: closed-loop spectral abscissa +13.16 1/s (unstable)'
"""

from __future__ import annotations

from typing import Sequence

from dobcert.core.text import format_intervals, format_number, format_plant

__all__ = ["CONDITION_WORDS", "METHOD_WORDS", "condition_lines", "method_line", "format_witness",
           "bisect_next", "refuted_lines", "command"]

#: What each checked condition means (the names are those of the certificate's margins).
CONDITION_WORDS = {
    "decay": "V = z' P E z decreases at every vertex",
    "decay_box": "V = z' P E z decreases over the whole box",
    "pe": "V = z' P E z is positive definite",
    "brl": "the H-infinity bound holds at every vertex",
    "curvature": "multiconvexity (P(theta) M(theta) between vertices)",
}
#: The Lyapunov structure of each method, in words.
METHOD_WORDS = {
    "pdlf": "Lyapunov matrix P affine in the plant parameters",
    "common": "one Lyapunov matrix P for the whole box",
    "box": "one Lyapunov matrix P with S-procedure multipliers for the box",
}


def condition_lines(conditions, verbose: int = 0) -> list[str]:
    """One line per checked condition: plain words, or the raw margins with ``verbose``.

    The curvature line (a multiconvexity term left slightly negative by rounding has its
    deficit added to the decay margin's requirement) is shown only with ``verbose``.
    """
    lines = []
    for c in conditions:
        if verbose:
            if c.name == "curvature":
                lines.append(f"margin {c.name:<10} {c.margin:.3e} (its deficit is charged to decay)")
            else:
                lines.append(f"margin {c.name:<10} {c.margin:.3e} (required > {c.required:.2e})")
        elif c.name != "curvature":
            verdict = "yes" if c.ok else "NO"
            lines.append(f"check           {CONDITION_WORDS.get(c.name, c.name)}: {verdict} "
                         f"(margin {c.margin:.3g}, needs > {c.required:.2g})")
    return lines


def method_line(method: str, formulation: str = "", curvature: str = "", verbose: int = 0) -> str:
    """``method          pdlf: Lyapunov matrix P affine ...``; the formulation and curvature mode with ``verbose``."""
    words = METHOD_WORDS.get(method, method)
    detail = f" ({formulation}, curvature {curvature})" if verbose and formulation else ""
    return f"method          {method}: {words}{detail}"


def format_witness(w) -> str:
    """An unstable (or stable) sample in words: plant, τ_q, τ_v and the spectral abscissa."""
    state = "unstable" if w.abscissa >= 0 else "stable"
    plant = format_plant(w.plant) if w.plant else "the actual plant"
    return (f"{plant} at tau_q = {format_number(w.tau_q, 4)} s, tau_v = {format_number(w.tau_v, 4)} s: "
            f"closed-loop spectral abscissa {w.abscissa:+.4g} 1/s ({state})")


def command(name: str, config: str | None, *flags: str) -> str:
    """A dobcert command line to try next (``config`` first, as the user gave it)."""
    return " ".join(["dobcert", name, *([config] if config else []), *flags])


def _cell_flags(cell) -> str:
    return f"--tau-q {format_number(cell[0], 4)} {format_number(cell[1], 4)}"


def _next_questions(cell, config: str | None, tau_v_max: float | None) -> list[str]:
    tv = [f"--tau-v-max {format_number(tau_v_max)}"] if tau_v_max is not None else []
    return [f"  {command('bisect', config, '--over tau-v', _cell_flags(cell), *tv)}   "
            "(the largest tau_v_max for which this cell is certified)",
            f"  {command('margin', config, _cell_flags(cell), *tv)}   "
            "(how much of the plant box is certified for this cell)"]


def bisect_next(result, config: str | None = None, tau_v_max: float | None = None) -> list[str]:
    """What a τ_q bisection that certified nothing found, and what to try; ``[]`` if it certified something.

    Names the witness of the refuted cell closest to stability (smallest abscissa), says
    whether a narrower range can help (only if the sampled set is not empty), and gives
    the next questions: ``bisect --over tau-v`` and ``margin`` on that cell.
    """
    if result.intervals:
        return []
    lo, hi = result.tau_q_range
    m = result.method
    lines = [f"{m}: nothing certified in [{format_number(lo, 4)}, {format_number(hi, 4)}] s "
             f"at tau_v_max = {format_number(result.tau_v_max)} s"]
    refuted = [c for c in result.cells if c.witness is not None]
    sampled = () if result.comparison is None else result.comparison.sampled_stable
    if refuted:
        best = min(refuted, key=lambda c: c.witness.abscissa)
        lines.append(f"  {len(refuted)} of {len(result.cells)} cells hold an unstable sampled plant; the least unstable:")
        lines.append(f"    {format_witness(best.witness)}")
        cell = best.tau_q
    else:
        cell = max(result.cells, key=lambda c: c.hi / c.lo).tau_q if result.cells else (lo, hi)
    if result.comparison is not None and not sampled:
        lines.append("  no tau_q in the range is stable at every sampled plant: a narrower range will not help; "
                     "lower --tau-v-max, or shrink the plant box")
    elif sampled:
        a, b = sampled[0]
        lines.append(f"  sampled stable set {format_intervals(sampled)} s: try a narrower range inside it "
                     f"(--tau-min {format_number(a * 1.01, 4)} --tau-max {format_number(b, 4)}) or raise --max-boxes")
    lines.append("next questions:")
    lines += _next_questions(cell, config, tau_v_max)
    return lines


def refuted_lines(witness, cell, tau_v_max: float, config: str | None = None,
                  tau_v_flag: float | None = None) -> list[str]:
    """``dobcert certify``'s answer for a cell that holds a re-checked unstable sampled plant."""
    a, b = cell
    return [
        "status          refuted (a sampled plant in the cell is unstable, so no certificate can exist; "
        "nothing was solved)",
        f"cell            tau_q in [{a:g}, {b:g}] s, tau_v in (0, {tau_v_max:g}] s",
        f"witness         {format_witness(witness)}",
        "next questions:",
        *_next_questions(cell, config, tau_v_flag),
        f"  {command('bisect', config, *([f'--tau-v-max {format_number(tau_v_flag)}'] if tau_v_flag else []))}"
        "   (the certified tau_q set over the default range)",
    ]


def sampled_ratio_text(intervals: Sequence) -> str:
    """The sampled row's ratio column: 1 per interval (itself over itself), "–" for an empty set."""
    return ", ".join("1" for _ in intervals) or "–"
