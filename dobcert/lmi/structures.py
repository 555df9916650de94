"""Lyapunov structures as objects: which terms P has, how P(u) is assembled, its curvature conditions.

A structure says, for a loop with p normalised parameters u ∈ [−1, 1]^p (``docs/theory.md``,
"LMI conditions"), which terms P_0, P_1, … the Lyapunov matrix has and which parameter
each term multiplies, ``P(u, τ) = Σ_k c_k(u) P_k(τ)`` with c_k(u) = 1 for a constant term
and c_k(u) = u_j for a term of parameter j. Each term is one copy of the block structure
of :func:`~dobcert.lmi.structure.p_matrix`. A term that multiplies u_j makes He(P(u) M(u))
quadratic in u_j, with second derivative 2 He(P_k M̃_j); the vertex conditions then prove
the box only under the multiconvexity (curvature) condition He(P_k(τ) M̃_j) + Λ ⪰ 0
(Gahinet, Apkarian & Chilali, IEEE TAC 41(3), 1996), one per :meth:`AffineStructure.curvature_terms`.

The programs (:mod:`dobcert.lmi.programs`, :mod:`dobcert.lmi.conic`), the checks
(:mod:`dobcert.lmi.check`, :mod:`dobcert.lmi.rational`), the gain programs
(:mod:`dobcert.lmi.recovery`), the A_f programs (:mod:`dobcert.lmi.af`) and the
:class:`~dobcert.certificates.certifier.Certifier` ask the structure object; none branches on
its name. A new structure is one :func:`register` call. Certificates store the name
(``"method"``), and :func:`get_structure` turns it back into the object.

Built in: ``common`` (one P for the box) and ``pdlf`` (P(u) = P_0 + Σ_j u_j P_j).

Examples
--------
>>> get_structure("pdlf").term_parameters(2), get_structure("common").term_parameters(2)
((None, 0, 1), (None,))
>>> get_structure("pdlf").coefficients((0.5, -1.0))
(1, 0.5, -1.0)
>>> get_structure("pdlf").curvature_terms(2)
((1, 0), (2, 1))
>>> structure_names()[:2]
('common', 'pdlf')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol, Sequence, runtime_checkable

import numpy as np

from dobcert.lmi.structure import LyapunovSolution, p_matrix

__all__ = ["Structure", "AffineStructure", "COMMON", "PDLF", "register", "unregister", "get_structure", "structure_names",
           "CURVATURE_NONE"]

#: The curvature label of a structure without curvature conditions.
CURVATURE_NONE = "none"


@runtime_checkable
class Structure(Protocol):
    """What the programs, checks and certifier ask of a Lyapunov structure."""

    @property
    def name(self) -> str: ...  # what certificates store as "method"

    @property
    def parameter_dependent(self) -> bool: ...  # P varies with u; a constant P embeds (the Certifier may try it first)

    def term_parameters(self, p: int) -> tuple: ...

    def n_terms(self, p: int) -> int: ...

    def coefficients(self, u: Sequence) -> tuple: ...

    def coefficient_matrix(self, U: np.ndarray) -> np.ndarray: ...

    def curvature_terms(self, p: int) -> tuple: ...

    def curvature(self, requested: str) -> str: ...

    def P(self, terms, u: Sequence, tau_q, tau_v, bmat: Callable = np.block): ...

    def embed(self, sol: LyapunovSolution, p: int) -> LyapunovSolution: ...


@dataclass(frozen=True)
class AffineStructure:
    """P affine in the normalised parameters: a constant term, and one term for each parameter
    if ``parameter_dependent``.

    Parameters
    ----------
    name : str
        The name certificates store (``"method"``) and ``--method`` takes.
    parameter_dependent : bool
        ``False``: P(u) = P_0 (a common P); ``True``: P(u) = P_0 + Σ_j u_j P_j.
    description : str
        One line for docs and tables.

    Raises
    ------
    ValueError
        If the name is empty or not a string.
    """

    name: str
    parameter_dependent: bool
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"a structure needs a non-empty name, got {self.name!r}")

    def term_parameters(self, p: int) -> tuple:
        """For each term of P, the index of the parameter it multiplies (``None``: the constant term)."""
        return (None, *range(p)) if self.parameter_dependent else (None,)

    def n_terms(self, p: int) -> int:
        """How many terms P has for p parameters (the K of the programs)."""
        return len(self.term_parameters(p))

    def coefficients(self, u: Sequence) -> tuple:
        """c(u): the coefficient of each term at the parameters u, ``P(u) = Σ_k c_k(u) P_k``.

        The constant term's coefficient is the integer 1, so that rationals stay exact.
        """
        return tuple(1 if j is None else u[j] for j in self.term_parameters(len(u)))

    def coefficient_matrix(self, U: np.ndarray) -> np.ndarray:
        """c(u) for a batch of vertices (rows of U, V × p): V × K."""
        U = np.asarray(U, dtype=float)
        cols = [np.ones(len(U)) if j is None else U[:, j] for j in self.term_parameters(U.shape[1])]
        return np.column_stack(cols)

    def curvature_terms(self, p: int) -> tuple:
        """(term k, parameter j) pairs whose multiconvexity He(P_k(τ) M̃_j) + Λ ⪰ 0 is required."""
        return tuple((k, j) for k, j in enumerate(self.term_parameters(p)) if j is not None)

    def curvature(self, requested: str) -> str:
        """The curvature label a certificate records: ``requested`` if the structure has
        curvature conditions (on some box), else ``"none"``."""
        return requested if self.parameter_dependent else CURVATURE_NONE

    def P(self, terms, u: Sequence, tau_q, tau_v, bmat: Callable = np.block):
        """P(u, τ) = Σ_k c_k(u) P_k(τ), each term through :func:`~dobcert.lmi.structure.p_matrix`."""
        return sum(c * p_matrix(t, tau_q, tau_v, bmat) for c, t in zip(self.coefficients(u), terms))

    def embed(self, sol: LyapunovSolution, p: int) -> LyapunovSolution:
        """A constant P (one term) as this structure's P: the other terms zero, the same matrix at every θ."""
        zero = {k: np.zeros_like(v) for k, v in sol.terms[0].items()}
        return LyapunovSolution(self.name, (sol.terms[0],) + (zero,) * (self.n_terms(p) - 1),
                                multipliers=sol.multipliers)


#: One P for the whole box (quadratic stability).
COMMON = AffineStructure("common", False, "one P for the box")
#: P(u) = P_0 + Σ_j u_j P_j with multiconvexity along each u_j.
PDLF = AffineStructure("pdlf", True, "P affine in the parameters, multiconvex")

_REGISTRY: dict[str, Structure] = {}


def register(structure: Structure) -> Structure:
    """Add a structure under its name (a name already registered is replaced only by an equal object).

    Raises
    ------
    ValueError
        If another structure already has the name.
    """
    have = _REGISTRY.get(structure.name)
    if have is not None and have != structure:
        raise ValueError(f"a different Lyapunov structure is already registered as {structure.name!r}")
    _REGISTRY[structure.name] = structure
    return structure


def unregister(name: str) -> None:
    """Remove a structure registered with :func:`register` (for tests; the built-in ones stay).

    Raises
    ------
    ValueError
        For a built-in structure, or a name not registered.
    """
    if name in _BUILTIN:
        raise ValueError(f"{name!r} is a built-in Lyapunov structure and cannot be removed")
    get_structure(name)
    del _REGISTRY[name]


def structure_names() -> tuple:
    """The registered names, built-in first."""
    return tuple(_REGISTRY)


def get_structure(name: str) -> Structure:
    """The structure registered as ``name``.

    Raises
    ------
    ValueError
        If no structure has that name (the message lists the names).
    """
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise ValueError(f"method must be one of {structure_names()}, got {name!r}") from None


register(COMMON)
register(PDLF)
_BUILTIN = frozenset(_REGISTRY)
