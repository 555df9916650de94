"""Solvers of a :class:`ConicProblem` through their own Python APIs: Clarabel and CVXOPT.

:class:`dobcert.lmi.conic.ConicProgram` assembles the full-loop LMIs as
``minimise ½xᵀPx + qᵀx subject to b − A x ∈ K``; the solvers here take that problem
without cvxpy. Both satisfy the :class:`~dobcert.lmi.solvers.Solver` protocol and map
their statuses through the explicit maps of :mod:`dobcert.lmi.solvers`
(:data:`~dobcert.lmi.solvers.CLARABEL_STATUS_MAP`, :data:`~dobcert.lmi.solvers.CVXOPT_STATUS_MAP`).
A solver status is only a hint: a cell is certified by :mod:`dobcert.lmi.check`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

from dobcert.lmi.solvers import (
    CLARABEL_STATUS_MAP,
    CVXOPT_STATUS_MAP,
    SOLVER_RETRIES,
    SolveOutcome,
    SolverStatus,
    captured_output,
    check_stop,
    seconds_left,
)

__all__ = ["ConicProblem", "ClarabelSolver", "CvxoptSolver", "cvxopt_available", "CVXOPT_MAXITERS"]

#: CVXOPT's iteration cap (its default is 100). Solves that certified took 8–22 iterations
#: on every program measured (paper, gap, synthetic loops of 8–40 states, box programs);
#: on gap's cells a stalled solve ran all 100 (1.9 s) and ended "unknown".
CVXOPT_MAXITERS = 40


@dataclass(frozen=True, eq=False)
class ConicProblem:
    """minimise ½xᵀPx + qᵀx subject to b − A x ∈ K, K a product of cones.

    ``cones`` are ("psd", n) (Clarabel's scaled upper-triangle svec of an n × n block),
    ("zero", k) or ("nonneg", k), in the order of A's rows. Built by
    :class:`dobcert.lmi.conic.ConicProgram`.
    """

    P: object
    q: object
    A: object
    b: object
    cones: tuple


@dataclass(frozen=True)
class ClarabelSolver:
    """Clarabel through its own Python API (``clarabel.DefaultSolver``), on a :class:`ConicProblem`.

    ``options`` are (key, value) pairs set on ``clarabel.DefaultSettings``. Statuses map
    through :data:`CLARABEL_STATUS_MAP`; the retries are those of :data:`SOLVER_RETRIES`
    for ``"CLARABEL"``, the same settings as through cvxpy.

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> prob = ConicProblem(sp.csc_matrix((1, 1)), np.ones(1), sp.csc_matrix(-np.ones((1, 1))), np.zeros(1),
    ...                     (("nonneg", 1),))
    >>> out = ClarabelSolver().solve(prob)   # min x s.t. x >= 0
    >>> out.status.value, abs(float(out.x[0])) < 1e-6
    ('optimal', True)
    """

    name: str = "CLARABEL"
    options: tuple = ()
    variant: str = ""
    #: time.perf_counter() reading the solve must end by (Clarabel's ``time_limit``); None: no limit
    stop_at: float | None = None
    backend: ClassVar[str] = "conic"  # what the Certifier hands it: a ConicProblem, not a cvxpy problem
    #: Clarabel's own statuses (clarabel.SolverStatus names).
    STATUS_MAP: ClassVar[dict] = CLARABEL_STATUS_MAP
    #: Settings on top of clarabel.DefaultSettings (verbose off is always set).
    DEFAULTS: ClassVar[tuple] = ()
    #: (variant, settings) tried on the same program after a solver_error; the same as through cvxpy.
    RETRIES: ClassVar[tuple] = SOLVER_RETRIES["CLARABEL"]

    def __post_init__(self) -> None:
        check_stop(self.stop_at)

    @property
    def label(self) -> str:
        return f"{self.name}[{self.variant}]" if self.variant else self.name

    def retries(self) -> tuple:
        if self.variant:
            return ()
        return tuple(ClarabelSolver(self.name, tuple(self.options) + tuple(extra), variant, self.stop_at)
                     for variant, extra in self.RETRIES)

    def solve(self, problem: ConicProblem) -> SolveOutcome:
        import clarabel
        import numpy as np
        import scipy.sparse as sp

        kinds = {"psd": clarabel.PSDTriangleConeT, "zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT}
        t0 = time.perf_counter()
        left = seconds_left(self.stop_at)
        if left is not None and left <= 0:
            return SolveOutcome(SolverStatus.USER_LIMIT, 0.0, 0.0, "time limit reached before the solve")
        try:
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            for key, value in (*self.DEFAULTS, *self.options):
                setattr(settings, key, value)
            if left is not None:
                settings.time_limit = min(float(settings.time_limit), left)
            cones = [kinds[k](int(n)) for k, n in problem.cones]
            with captured_output() as out:  # Clarabel prints from Rust when verbose: never on our stdout
                sol = clarabel.DefaultSolver(sp.csc_matrix(problem.P), np.asarray(problem.q, float),
                                             sp.csc_matrix(problem.A), np.asarray(problem.b, float), cones,
                                             settings).solve()
        except (ArithmeticError, ValueError, RuntimeError, TypeError, AttributeError, KeyError) as exc:
            return SolveOutcome(SolverStatus.RAISED, None, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}")
        status = self.STATUS_MAP.get(str(sol.status), SolverStatus.UNKNOWN)
        x = np.asarray(sol.x, dtype=float) if status.has_solution else None
        return SolveOutcome(status, float(sol.solve_time), time.perf_counter() - t0, str(sol.status), "".join(out),
                            iterations=int(sol.iterations), x=x)


def cvxopt_available() -> bool:
    """CVXOPT is importable (a dependency of dobcert; absent only in a broken install)."""
    try:
        import cvxopt  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass(frozen=True)
class CvxoptSolver:
    """CVXOPT's ``solvers.conelp`` on a :class:`ConicProblem` (no cvxpy in between).

    Why a second interior-point solver: the full-loop LMIs have a dense coefficient
    matrix (every entry of P enters every vertex block). Clarabel factors the sparse KKT
    system, and its ordering eliminates the variables first, which fills the whole
    system: one iteration of a 24-state ``common`` program (300 variables, 21 blocks of
    size 24) takes 1.5 s. CVXOPT eliminates the cone blocks and solves the dense Schur
    complement with LAPACK, 0.2 s per iteration on the same program (docs/theory.md,
    section 5; benchmarks/README.md). On small programs (8 states) Clarabel is faster,
    so :class:`~dobcert.certificates.certifier.Certifier` puts CVXOPT first only from
    ``CertifyOptions.dense_from`` states on.

    Clarabel's PSD rows are the scaled upper triangle (off-diagonals × √2); CVXOPT wants
    the whole block column by column, so each svec row becomes the two mirrored entries
    divided by √2 (the diagonal as it is). Both solve ``b − A x ∈ K``; ``zero`` cones
    become CVXOPT's equality constraints. ``options`` are (key, value) pairs of
    ``cvxopt.solvers.options`` (``maxiters``, ``abstol``, ``reltol``, ``feastol``).

    Examples
    --------
    >>> import numpy as np, scipy.sparse as sp
    >>> prob = ConicProblem(sp.csc_matrix((1, 1)), np.ones(1), sp.csc_matrix(-np.ones((1, 1))), np.zeros(1),
    ...                     (("nonneg", 1),))
    >>> out = CvxoptSolver().solve(prob)   # min x s.t. x >= 0
    >>> out.status.value, abs(float(out.x[0])) < 1e-6
    ('optimal', True)
    """

    name: str = "CVXOPT"
    options: tuple = ()
    #: time.perf_counter() reading the solve must end by; None: no limit (see :meth:`solve`)
    stop_at: float | None = None
    backend: ClassVar[str] = "conic"
    #: CVXOPT's conelp statuses.
    STATUS_MAP: ClassVar[dict] = CVXOPT_STATUS_MAP
    #: cvxopt.solvers.options under ``options``.
    DEFAULTS: ClassVar[tuple] = (("show_progress", False), ("maxiters", CVXOPT_MAXITERS))

    def __post_init__(self) -> None:
        check_stop(self.stop_at)

    @property
    def label(self) -> str:
        return self.name

    def retries(self) -> tuple:
        return ()

    def solve(self, problem: ConicProblem) -> SolveOutcome:
        """Solve with ``conelp``; with ``stop_at``, the solve ends with ``user_limit`` at the
        first factorisation after it.

        CVXOPT has no time limit of its own. Its interior-point loop factors the KKT system
        once per iteration through the ``kktsolver`` it is given: here its own default for
        cone programs (``misc.kkt_qr``, what ``conelp`` builds when none is given), wrapped
        so that it raises :class:`_TimeUp` once the clock is past ``stop_at``. The limit is
        kept to within one iteration.
        """
        import numpy as np
        import scipy.sparse as sp

        t0 = time.perf_counter()
        left = seconds_left(self.stop_at)
        if left is not None and left <= 0:
            return SolveOutcome(SolverStatus.USER_LIMIT, 0.0, 0.0, "time limit reached before the solve")
        out: list = []
        factored = [0]
        try:
            import cvxopt
            from cvxopt import misc, solvers

            if sp.csc_matrix(problem.P).nnz:
                raise ValueError("CVXOPT's conelp takes a linear objective only (P must be zero)")
            G, h, A, b, dims = _cvxopt_form(problem)
            spm = lambda M: cvxopt.spmatrix(M.data.tolist(), M.row.tolist(), M.col.tolist(), size=M.shape)
            opts = {**dict(self.DEFAULTS), **dict(self.options)}
            Gc = spm(G)
            Ac = spm(A) if A is not None else cvxopt.spmatrix([], [], [], (0, G.shape[1]))
            bc = cvxopt.matrix(b) if A is not None else cvxopt.matrix(0.0, (0, 1))
            factor = misc.kkt_qr(Gc, dims, Ac)
            stop = self.stop_at

            def kktsolver(W):
                if stop is not None and time.perf_counter() >= stop:
                    raise _TimeUp(factored[0])
                factored[0] += 1
                return factor(W)

            with captured_output() as out:
                sol = solvers.conelp(cvxopt.matrix(np.asarray(problem.q, float)), Gc, cvxopt.matrix(h), dims,
                                     Ac, bc, options=opts, kktsolver=kktsolver)
        except _TimeUp as exc:
            wall = time.perf_counter() - t0
            return SolveOutcome(SolverStatus.USER_LIMIT, wall, wall, f"time limit: stopped after {exc} factorisations",
                                "".join(out), iterations=int(exc.args[0]))
        except (ArithmeticError, ValueError, RuntimeError, TypeError, ImportError) as exc:
            return SolveOutcome(SolverStatus.RAISED, None, time.perf_counter() - t0, f"{type(exc).__name__}: {exc}",
                                "".join(out))
        wall = time.perf_counter() - t0
        status = self.STATUS_MAP.get(str(sol["status"]), SolverStatus.UNKNOWN)
        x = np.asarray(sol["x"], dtype=float).ravel() if status.has_solution and sol["x"] is not None else None
        return SolveOutcome(status, wall, wall, str(sol["status"]), "".join(out),
                            iterations=int(sol.get("iterations") or 0), x=x)


class _TimeUp(Exception):
    """Raised inside CVXOPT's iteration by the wrapped KKT factorisation once ``stop_at`` has passed
    (internal: :meth:`CvxoptSolver.solve` turns it into ``user_limit``)."""


def _cvxopt_form(problem: ConicProblem):
    """(G, h, A, b, dims) of CVXOPT's conelp from Clarabel's rows: nonneg first, then the PSD blocks."""
    import numpy as np
    import scipy.sparse as sp

    A = sp.csr_matrix(problem.A)
    rhs = np.asarray(problem.b, dtype=float)
    lin, psd, eq, sizes, r = [], [], [], [], 0
    for kind, n in problem.cones:
        n = int(n)
        if kind == "psd":
            k = n * (n + 1) // 2
            iu, ju = np.triu_indices(n)  # row-major upper triangle ...
            order = np.lexsort((iu, ju))  # ... reordered column by column (Clarabel's svec)
            i, j = iu[order], ju[order]
            w = np.where(i == j, 1.0, 1.0 / np.sqrt(2.0))
            off = i != j
            T = sp.csr_matrix((np.r_[w, w[off]], (np.r_[i + j * n, (j + i * n)[off]], np.r_[np.arange(k),
                               np.arange(k)[off]])), shape=(n * n, k))
            psd.append((T @ A[r:r + k], T @ rhs[r:r + k]))
            sizes.append(n)
            r += k
        elif kind == "nonneg":
            lin.append((A[r:r + n], rhs[r:r + n]))
            r += n
        elif kind == "zero":
            eq.append((A[r:r + n], rhs[r:r + n]))
            r += n
        else:
            raise ValueError(f"cone kind {kind!r} has no CVXOPT form")
    parts = lin + psd
    G = sp.vstack([g for g, _ in parts]).tocoo()
    h = np.concatenate([v for _, v in parts])
    Aeq = sp.vstack([g for g, _ in eq]).tocoo() if eq else None
    beq = np.concatenate([v for _, v in eq]) if eq else None
    return G, h, Aeq, beq, {"l": int(sum(g.shape[0] for g, _ in lin)), "q": [], "s": sizes}
