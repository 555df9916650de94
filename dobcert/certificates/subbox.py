"""Sub-boxes of a loop's plant box: the box as data, the loop narrowed to a sub-box, and halves.

Shared by the box partitions (:mod:`dobcert.certificates.partition`), the gain covers
(:mod:`dobcert.certificates.gain_cover`) and the partition screen
(:mod:`dobcert.certificates.screen`).

Examples
--------
>>> import dobcert
>>> loop = dobcert.examples.paper()
>>> box_of(loop)
(('g', 1.0, 4.0), ('F2[1]', -3.0, -2.0))
>>> halves(loop, box_of(loop), 0)[1][0]
(('g', 1.0, 2.5), ('F2[1]', -3.0, -2.0))
"""

from __future__ import annotations

from dataclasses import replace
from typing import Mapping

import numpy as np

from dobcert.core.exceptions import ModelError

__all__ = ["Box", "box_of", "narrowed_loop", "halves"]

Box = tuple  # ((name, lo, hi), ...) in the order of loop.plant.parameters


def box_of(loop) -> Box:
    """The loop's plant box as ((name, lo, hi), ...) in the order of its parameters."""
    return tuple((p.name, float(p.lo), float(p.hi)) for p in loop.plant.parameters)


def narrowed_loop(loop, box: Mapping[str, tuple[float, float]] | Box):
    """The loop with its plant box narrowed to ``box`` (name → (lo, hi); others unchanged).

    Works on every plant kind: a normal-form box narrows its entries
    (:meth:`~dobcert.model.plant.PlantBox.narrowed`), an affine family (a transfer
    function) its θ, with the same base and directions
    (:meth:`~dobcert.model.affine.AffinePlantBox.narrowed`).

    Raises
    ------
    ModelError
        If a name is not an uncertain parameter or an interval leaves the loop's box.
    """
    box = {n: (lo, hi) for n, lo, hi in box} if not isinstance(box, Mapping) else dict(box)
    plant = loop.plant.narrowed(box)
    actual = loop.actual if loop.actual is not None and plant.contains(loop.actual, rtol=0.0) is None else None
    return replace(loop, plant=plant, actual=actual)


def halves(loop, bx: Box, j: int) -> tuple[float, tuple] | None:
    """(split point, the two halves) of sub-box ``bx`` along parameter ``j``: at the midpoint,
    or the nearest float to it whose halves narrow the loop exactly (a transfer function's
    numerator, :meth:`~dobcert.model.transfer.UncertainTF.narrowed`); None if none is found."""
    name, lo, hi = bx[j]
    m = (lo + hi) / 2
    candidates, up, down = [m], m, m
    for _ in range(16):
        up, down = float(np.nextafter(up, np.inf)), float(np.nextafter(down, -np.inf))
        candidates += [up, down]
    for at in candidates:
        if not (lo < at < hi):  # cannot halve in floating point
            continue
        kids = (bx[:j] + ((name, lo, at),) + bx[j + 1:], bx[:j] + ((name, at, hi),) + bx[j + 1:])
        try:
            for k in kids:
                narrowed_loop(loop, k)
        except ModelError:
            continue
        return at, kids
    return None
