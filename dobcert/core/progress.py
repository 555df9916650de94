"""Progress of a long computation, as the computing layers report it.

A search takes an optional ``progress`` callback and calls it with a :class:`ProgressStep`
after each unit of work (an LMI solve, a sampled scale, a cell). The layers below the CLI
never draw anything: ``dobcert.cli.progress`` turns the steps into a bar on stderr when
stderr is a terminal. A step knows either its ``total`` (the number of units, so that an
estimate of the time left can be shown) or only a ``budget`` (the most units the search may
take, e.g. LMI solves of ``max_solves``), or neither.

Examples
--------
>>> ProgressStep("sub-boxes", 3, budget=15, info="last: infeasible").count
'3 of max 15'
>>> ProgressStep("cells", 2, total=6).count
'2/6'
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

__all__ = ["ProgressStep", "ProgressCallback", "report"]


@dataclass(frozen=True)
class ProgressStep:
    """One report: ``done`` units of the stage ``stage`` finished.

    Parameters
    ----------
    stage : str
        What is being done, e.g. "LMI solves".
    done : int
        Units finished, at least 0.
    total : int, optional
        The number of units when known in advance.
    budget : int, optional
        The most units the search may take when the total is not known.
    info : str
        A short note on the last unit (its cell, its status).
    """

    stage: str
    done: int
    total: int | None = None
    budget: int | None = None
    info: str = ""

    def __post_init__(self):
        if not isinstance(self.done, int) or self.done < 0:
            raise ValueError(f"progress step done must be an integer >= 0, got {self.done!r}")
        if self.total is not None and self.budget is not None:
            raise ValueError("a progress step has a total or a budget, not both")
        for name in ("total", "budget"):
            v = getattr(self, name)
            if v is not None and (not isinstance(v, int) or v < 0):
                raise ValueError(f"progress step {name} must be an integer >= 0, got {v!r}")

    @property
    def count(self) -> str:
        """``done/total``, ``done of max budget`` or ``done``."""
        if self.total is not None:
            return f"{self.done}/{self.total}"
        if self.budget is not None:
            return f"{self.done} of max {self.budget}"
        return str(self.done)


#: The callback type of every ``progress`` argument that takes steps.
ProgressCallback = Callable[[ProgressStep], None]


def report(progress: ProgressCallback | None, stage: str, done: int, *, total: int | None = None,
           budget: int | None = None, info: str = "") -> None:
    """Call ``progress`` with one step, if there is a callback."""
    if progress is not None:
        progress(ProgressStep(stage, done, total=total, budget=budget, info=info))
