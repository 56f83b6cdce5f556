"""The contract between a site's simulation and the runtime that steps it.

A site is a :class:`Participant`: the runtime hands it a :class:`SiteContext` (its
scenario, its :class:`Outbox`, its logger, its timing values) and calls :meth:`step`
with the :class:`Inbound` messages that take effect in the step; a participant with a
finer internal step walks its ticks with a :class:`Ticker`. Nothing here touches the bus.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections import defaultdict
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, TypeVar

from sides.bus import keys
from sides.bus.messages import Message, Telemetry


@dataclass(frozen=True, slots=True)
class Inbound:
    """A message handed to a participant: where it came from, when it takes effect, what it is."""

    key: str
    due_ns: int
    message: Message
    payload: bytes


_M = TypeVar("_M", bound=Message)


class Outbox:
    """Messages a participant publishes during a step; numbers them per key.

    Each message is counted in the *done* report of one step: by default the step that
    publishes it, or a later one named by ``count_in_step`` (the network publishes a
    delivery batch several steps ahead with lookahead, yet counts it in the step plain
    lockstep would publish it in, so that both modes report and record the same).
    """

    def __init__(self) -> None:
        self._seq: dict[str, int] = defaultdict(int)
        self._pending: list[tuple[str, Message, int | None]] = []

    def publish(
        self, suffix: str, cls: type[_M], count_in_step: int | None = None, **fields: Any
    ) -> _M:
        """Build a ``cls`` message with the next sequence number of ``suffix`` and queue it."""
        msg = cls(seq=self._seq[suffix], **fields)
        self._seq[suffix] += 1
        self._pending.append((suffix, msg, count_in_step))
        return msg

    def take(self) -> list[tuple[str, Message]]:
        """The queued messages, in publication order; empties the queue."""
        return [(suffix, msg) for suffix, msg, _ in self.take_counted()]

    def take_counted(self) -> list[tuple[str, Message, int | None]]:
        """The queued messages with the step each is counted in (None: the current one), in
        publication order; empties the queue."""
        out, self._pending = self._pending, []
        return out


@dataclass
class SiteContext:
    """What a participant may use of its process: scenario, outbox, logger, timing values."""

    role: str
    scenario: Any
    outbox: Outbox
    log: logging.Logger
    #: Wall-clock measurements of the current step, published on ``<site>/timing``.
    timing: dict[str, float] = field(default_factory=dict)
    #: Per-tick wall-clock costs of the current step (ms, in tick order), published with
    #: ``timing`` as ``Timing.samples``: what p50 and p99 over single ticks are computed from.
    samples: dict[str, list[float]] = field(default_factory=dict)

    def sample(self, name: str, value_ms: float) -> None:
        """Add one tick's cost (ms) to the series ``name`` of the current step's timing."""
        self.samples.setdefault(name, []).append(value_ms)

    def publish(
        self, suffix: str, cls: type[_M], count_in_step: int | None = None, **fields: Any
    ) -> _M:
        """Publish a message at the end of the current step (see :meth:`Outbox.publish`)."""
        return self.outbox.publish(suffix, cls, count_in_step, **fields)

    def telemetry(self, t_ns: int, values: dict[str, float | list[float]]) -> None:
        """Publish named internal signals sampled at ``t_ns`` on ``<site>/telemetry``."""
        self.outbox.publish(
            keys.telemetry(self.role), Telemetry, t_ns=t_ns, site=self.role, values=values
        )


class Participant(ABC):
    """One site's simulation, stepped by the :class:`Runtime`.

    Subclasses set the class variables that say what a step waits for, and
    implement :meth:`step`.
    """

    #: The role this participant plays (``master``, ``slave``, ``network``).
    role: ClassVar[str]
    #: Key suffix patterns delivered to :meth:`step` as they are published (the network's input).
    listens: ClassVar[tuple[str, ...]] = ()
    #: Roles whose step-k output (their *done* and every counted message) gates step k.
    waits_for: ClassVar[tuple[str, ...]] = ()
    #: Whether step k waits for the network's delivery batch k.
    receives_batches: ClassVar[bool] = True
    #: Lockstep with lookahead: whether, once it had to wait, the participant resumes only
    #: when it can run the rest of its window (True), or as soon as its next step can run.
    resumes_by_window: ClassVar[bool] = True
    #: Roles this participant exchanges messages with directly (besides the orchestrator).
    peers: ClassVar[tuple[str, ...]] = ("network",)
    #: The step of realtime mode; None means the scenario's communication step.
    realtime_step_ns: ClassVar[int | None] = None

    def __init__(self, ctx: SiteContext) -> None:
        self.ctx = ctx

    def on_grant(self, step: int, t_ns: int, h_ns: int) -> None:  # noqa: B027 - optional hook
        """Called when grant ``step`` arrives, before waiting for its inputs."""

    @abstractmethod
    def step(self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]) -> None:
        """Advance the simulation from ``t_ns`` to ``t_ns + h_ns``.

        ``inbox`` holds the messages that take effect in this step, in order
        of ``due_ns``; each must be applied at its due time. What the step
        samples is published through ``self.ctx``.
        """

    def on_set(self, changes: dict[str, Any]) -> None:  # noqa: B027 - optional hook
        """Run-time parameters changed; ``self.ctx.scenario`` already holds the new values."""

    def safe_stop(self, reason: str) -> None:  # noqa: B027 - optional hook
        """Bring the simulated hardware into a safe state (the run is aborted)."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """The run ended normally."""


class Ticker:
    """The internal ticks of a participant's steps, with the messages that take effect at each.

    A participant with an internal step dt (e.g. 1 ms physics in a 20 ms communication
    step) calls it every step: it yields ``(tick_ns, messages)`` for tick = t, t + dt, …
    < t + h, and a message takes effect at the first tick at or after its due time
    (``inbox`` is in order of due time), so each is applied at its due time rounded up
    to the tick. A message due after the step's last tick (in (t + h − dt, t + h)) takes
    effect at the first tick of the next step, t + h: it is carried over, never dropped.
    """

    def __init__(self, dt_ns: int) -> None:
        if dt_ns <= 0:
            raise ValueError(f"dt_ns must be > 0, got {dt_ns}")
        self.dt_ns = dt_ns
        self._carried: list[Inbound] = []

    def __call__(
        self, t_ns: int, h_ns: int, inbox: Sequence[Inbound]
    ) -> Iterator[tuple[int, list[Message]]]:
        pending = [*self._carried, *inbox]
        self._carried = []
        i = 0
        for tick in range(t_ns, t_ns + h_ns, self.dt_ns):
            due = []
            while i < len(pending) and pending[i].due_ns <= tick:
                due.append(pending[i].message)
                i += 1
            yield tick, due
        self._carried = list(pending[i:])
