"""A progress bar with simulated time and realtime factor (rich), off when not a terminal."""

from __future__ import annotations

import sys
import time
from types import TracebackType

from rich.progress import BarColumn, Progress, TaskID, TextColumn, TimeElapsedColumn

#: Smallest wall time between two redraws.
REDRAW_PERIOD_S = 0.1


class RunProgress:
    """``with RunProgress(duration_s) as p: p.update(sim_s)``."""

    def __init__(self, duration_s: float, *, enabled: bool = True) -> None:
        self.duration_s = duration_s
        self.enabled = enabled and sys.stderr.isatty()
        self._progress: Progress | None = None
        self._task: TaskID | None = None
        self._wall0 = time.perf_counter()
        self._last_draw = 0.0

    def __enter__(self) -> RunProgress:
        self._wall0 = time.perf_counter()
        if self.enabled:
            self._progress = Progress(
                TextColumn("[bold]sim"),
                BarColumn(),
                TextColumn("{task.fields[sim]:8.2f} / {task.total:.1f} s"),
                TextColumn("RTF {task.fields[rtf]:6.2f}×"),
                TimeElapsedColumn(),
                transient=False,
            )
            self._progress.__enter__()
            self._task = self._progress.add_task("run", total=self.duration_s, sim=0.0, rtf=0.0)
        return self

    def update(self, sim_s: float) -> None:
        """Show simulated time ``sim_s`` and the realtime factor so far."""
        if self._progress is None or self._task is None:
            return
        now = time.perf_counter()
        if now - self._last_draw < REDRAW_PERIOD_S and sim_s < self.duration_s:
            return
        self._last_draw = now
        rtf = sim_s / max(now - self._wall0, 1e-9)
        self._progress.update(self._task, completed=sim_s, sim=sim_s, rtf=rtf)

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self._progress is not None:
            self._progress.__exit__(exc_type, exc, tb)
