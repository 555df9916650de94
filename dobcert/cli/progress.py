"""One progress line on stderr for every long command (bisect, certify, margin, recovery, map, sweep).

:class:`ProgressLine` draws the :class:`~dobcert.core.progress.ProgressStep` reports of
the computing layers with ``rich``: the stage, a bar, done/total with an estimate of the
time left when the total is known, "done of max budget" when only a budget is (a search
whose length is unknown), a note on the last unit and the elapsed time. It draws only when
stderr is a terminal and ``--json`` is off; otherwise nothing at all is written (a pipe, a
file, a JSON consumer see no progress). The line is removed when the command ends.

Examples
--------
>>> with ProgressLine(quiet=True) as line:    # off a terminal or under --json: silent
...     line(ProgressStep("LMI solves", 1, budget=30, info="k = 1 certified"))
...     line.enabled
False
"""

from __future__ import annotations

from typing import Any

from dobcert.core.progress import ProgressStep

__all__ = ["ProgressLine", "ProgressStep"]


def _columns() -> tuple:
    from rich.progress import BarColumn, ProgressColumn, SpinnerColumn, TextColumn, TimeElapsedColumn
    from rich.text import Text

    class Count(ProgressColumn):
        """done/total, or done of max budget."""

        def render(self, task) -> Text:
            return Text(task.fields.get("count", ""), style="progress.download")

    class Left(ProgressColumn):
        """The time left, only when the total is known and some units are done."""

        def render(self, task) -> Text:
            left = task.time_remaining
            if task.total is None or not task.completed or task.finished or left is None:
                return Text("")
            m, s = divmod(int(round(left)), 60)
            return Text(f"~{m}:{s:02d} left", style="progress.remaining")

    return (SpinnerColumn(), TextColumn("{task.description}"), BarColumn(bar_width=16), Count(),
            TextColumn("{task.fields[info]}"), TimeElapsedColumn(), Left())


class ProgressLine:
    """A transient rich progress line on stderr, one task per stage.

    Parameters
    ----------
    args : argparse.Namespace, optional
        Its ``json`` flag (if any) silences the line.
    quiet : bool
        Silence the line whatever stderr is.

    Call it with a :class:`ProgressStep` (it is the ``progress`` callback of the searches),
    or call :meth:`stage` to name what runs next (a spinner and the elapsed time).
    """

    def __init__(self, args: Any = None, *, quiet: bool = False):
        from rich.console import Console
        from rich.progress import Progress

        console = Console(stderr=True)
        self.enabled = bool(console.is_terminal and not quiet and not getattr(args, "json", False))
        self.bar = Progress(*_columns(), console=console, transient=True, disable=not self.enabled)
        self._task: Any = None
        self._stage: str | None = None

    def __enter__(self) -> "ProgressLine":
        self.bar.__enter__()
        return self

    def __exit__(self, *exc) -> None:
        self.bar.__exit__(*exc)

    def stage(self, description: str, info: str = "") -> None:
        """Start a stage of unknown length (spinner, elapsed time)."""
        self(ProgressStep(description, 0, info=info))

    def __call__(self, step: ProgressStep) -> None:
        if step.stage != self._stage:
            if self._task is not None:
                self.bar.remove_task(self._task)
            self._task = self.bar.add_task(step.stage, total=step.total, count="", info="")
            self._stage = step.stage
        self.bar.update(self._task, completed=step.done, count=step.count if step.done or step.total or step.budget
                        else "", info=step.info)
