"""Built-in example loops: one factory per published (or documented) example.

Each factory returns a fresh, validated :class:`~dobcert.model.loop.DOBLoop`; tests, docs,
the CLI and the benchmarks all use these, so the numbers they report are of one loop.

* :func:`paper` — Section 5 of Joo (2024), shipped as ``paper.toml`` (a template);
* :func:`zero_dynamics` — ν = 1 with one zero (n − ν = 1) and a PI controller (h = 1);
* :func:`triple` — ν = 3, Q(s) = 1/(τs + 1)³, whose Lemma 1 interval has a finite end (g/g_n < 9);
* :func:`gap` — ν = 1 with one zero and a fourth-order Q whose Lemma 1 set is two intervals,
  the g-box spanning the gap (the hard case of README's "Known limits");
* :func:`~dobcert.model.examples.synthetic.synthetic` — seeded random loops of any dimensions.

The last four are not from the paper; they are documented test cases of its class.

Examples
--------
>>> import dobcert
>>> loop = dobcert.examples.paper()
>>> loop.name, loop.source, loop.tau_v_max
('paper example', 'builtin:paper', 0.02)
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from dobcert.model.loop import DOBLoop

__all__ = ["paper", "zero_dynamics", "triple", "gap", "synthetic", "config_path", "paper_config_path", "BUILTIN"]


def config_path(name: str) -> Path:
    """Path of a shipped example config, e.g. ``config_path("paper")``."""
    return Path(str(resources.files(__package__).joinpath(f"{name}.toml")))


def paper_config_path() -> Path:
    """Path of the shipped ``paper.toml`` (copy it as a template for a config file)."""
    return config_path("paper")


def _builtin(name: str) -> DOBLoop:
    from dobcert.model.config import loads

    return loads(config_path(name).read_text(encoding="utf-8"), f"builtin:{name}")


def paper() -> DOBLoop:
    """The example of Joo (2024), Section 5, in the box spanned by plant and nominal model.

    Plant ẋ = [[0, 1], [0, f]] x + [0; g](u + d), y = x_1 with g ∈ [1, 4], f ∈ [−3, −2]
    (the true plant is g = 4, f = −2); nominal g_n = 1, F̄2 = [0, −3]; outer loop
    u_r = 3(y_r − y); Q(s) = 1/(τ_q s + 1)²; actuator τ_v v̇ = [[0, 1], [−1, −2]] v + [0; 1] u_v,
    u = v_1, with τ̄_v = 0.02 (the paper's Section 5).

    Returns
    -------
    DOBLoop

    Examples
    --------
    >>> paper().actual.g
    4.0
    """
    return _builtin("paper")


def zero_dynamics() -> DOBLoop:
    """ν = 1 plant with one stable zero (S = −2), PI outer loop, second-order actuator.

    Box: g ∈ [1, 2], F1 ∈ [0.5, 1], F2 ∈ [−1.5, −0.5]; nominal g_n = 1, F̄2 = −1 with no
    zero dynamics (n̄ = ν ≠ n); τ̄_v = 0.02. Shipped as ``zero_dynamics.toml``.

    Examples
    --------
    >>> zero_dynamics().controller.h, zero_dynamics().plant.nz
    (1, 1)
    """
    return _builtin("zero_dynamics")


def triple() -> DOBLoop:
    """ν = 3 plant, Q(s) = 1/(τs + 1)³, static outer loop u_r = y_r − y, τ̄_v = 0.02.

    Lemma 1 by hand: p_b(s) = s³ + 3s² + 3s + g/g_n is Hurwitz iff 0 < g/g_n < 9 (Routh:
    3·3 > g/g_n). Shipped as ``triple.toml``.

    Examples
    --------
    >>> triple().plant.nu
    3
    """
    return _builtin("triple")


def gap() -> DOBLoop:
    """ν = 1 plant with one zero, Q of order 4 over 3, g ∈ [1, 5] spanning Lemma 1's gap; τ̄_v = 1e-6.

    p_b(s) = s⁴ + (2.1 + 0.3r)s³ + (2.3 + 0.755r)s² + (1.8 + 0.6r)s + (1 + r), r = g/g_n − 1,
    is Hurwitz iff g ∈ (0, 2.878) ∪ (3.216, ∞) (``dobcert af``): both ends of the box are
    A_f-stable, a band inside it is not, so Theorem 1 does not apply and small τ_q is
    unstable near g ≈ 3. One affine P(g) per τ_q cell is too little near the lower edge of
    the stable τ_q set; box partitions (:mod:`dobcert.certificates.partition`) certify there.
    Shipped as ``gap.toml``.

    Examples
    --------
    >>> loop = gap()
    >>> loop.plant.g.tolist(), loop.nominal.g
    ([[1.0, 5.0]], 1.0)
    >>> loop.qfilter.a.tolist(), loop.qfilter.c.tolist()   # p_b = s⁴ + Σ_i (a_i + r c_i) s^i
    ([1.0, 1.8, 2.3, 2.1], [1.0, 0.6, 0.755, 0.3])

    Lemma 1's set itself is a reference, a layer above the model
    (:func:`dobcert.references.lemma1.af_symbolic`; tests/model/test_examples_gap.py).
    """
    return _builtin("gap")


from dobcert.model.examples.synthetic import synthetic  # noqa: E402

#: Name → factory, for ``--example NAME`` style look-ups.
BUILTIN = {"paper": paper, "zero_dynamics": zero_dynamics, "triple": triple, "gap": gap}
