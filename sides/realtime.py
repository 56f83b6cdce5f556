"""Realtime mode's clock and scheduling: how late each tick is, and who gets a CPU first.

A realtime run is (here) four processes on two cores with 1 ms deadlines: the master site
and the network tick every 1 ms and need ~0.1 ms of it, the robot site's 5 ms cycle needs
2–3 ms, the orchestrator records. Under Linux's fair scheduler they take turns in slices
of milliseconds, and each process is its own scheduling group (autogroup: each site is
launched in a session of its own), so a thread's niceness weighs it only against the other
threads of its own process. The plan, rate-monotonic scheduling (Liu & Layland: the
shorter the period, the higher the priority) with one partition:

- the sites with ticks of at most :attr:`RealtimePlan.fifo_max_tick_ns` (the master and the
  network) run every thread under ``SCHED_FIFO``: a woken tick preempts ordinary work at
  once. Among them the cheaper tick goes first (the network: a 1 ms tick of ~0.05 ms),
  so the one that waits behind the other waits least;
- every other site gets its process group's niceness lowered
  (:attr:`RealtimePlan.group_niceness`), above the orchestrator's recording;
- launched locally on two or more CPUs, the robot site gets a CPU of its own and the
  other processes share the rest (:func:`cpu_partition`): a 1 ms site that preempted the
  robot would stretch its cycle, and the robot's cycle is the one that comes closest to
  its period.

The measurements behind each choice are in ``docs/speed.md`` ("Who gets a CPU first").
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass, field

from sides.units import NS_PER_MS

log = logging.getLogger(__name__)

#: The environment variable through which the orchestrator gives a site it launches its
#: CPUs (comma-separated numbers), applied to every thread in realtime mode.
CPUS_VARIABLE = "TELEWALK_CPUS"
#: The role that gets a CPU of its own.
OWN_CPU_ROLE = "slave"


#: The 1 ms sites' ``SCHED_FIFO`` priorities: the network's tick is the cheaper one.
FIFO_PRIORITY: dict[str, int] = {"network": 30, "master": 20}


@dataclass(frozen=True)
class RealtimePlan:
    """Who runs first in realtime mode (see the module docstring)."""

    fifo_max_tick_ns: int = 1 * NS_PER_MS
    """Sites whose control tick is at most this run under ``SCHED_FIFO``."""
    fifo_priority: dict[str, int] = field(default_factory=lambda: dict(FIFO_PRIORITY))
    """``SCHED_FIFO`` priority (1–99) of each such role (others: ``default_fifo_priority``)."""
    default_fifo_priority: int = 10
    group_niceness: int = -10
    """Niceness of the process group of a site not under ``SCHED_FIFO``."""

    def priority(self, role: str) -> int:
        return self.fifo_priority.get(role, self.default_fifo_priority)


def cpu_partition(roles: Iterable[str], cpus: Iterable[int]) -> dict[str, set[int]]:
    """The CPUs of each local site: :data:`OWN_CPU_ROLE` alone on the highest CPU, every
    other role on the rest; empty with fewer than two CPUs or without that role. The
    orchestrator is left where the scheduler puts it."""
    available = sorted(cpus)
    roles = list(roles)
    if len(available) < 2 or OWN_CPU_ROLE not in roles:
        return {}
    own, rest = {available[-1]}, set(available[:-1])
    return {role: (own if role == OWN_CPU_ROLE else rest) for role in roles}


def format_cpus(cpus: set[int]) -> str:
    return ",".join(str(c) for c in sorted(cpus))


def parse_cpus(text: str) -> set[int]:
    """``"0,1"`` → {0, 1}; a clear error naming the variable on anything else."""
    try:
        cpus = {int(part) for part in text.split(",") if part.strip()}
    except ValueError:
        raise ValueError(f"{CPUS_VARIABLE}={text!r}: not a comma-separated list of CPUs") from None
    if not cpus or min(cpus) < 0:
        raise ValueError(f"{CPUS_VARIABLE}={text!r}: not a comma-separated list of CPUs")
    return cpus


def _threads() -> list[int]:
    return [int(t) for t in os.listdir("/proc/self/task")]


def apply_plan(role: str, tick_ns: int, plan: RealtimePlan | None = None) -> str:
    """Schedule every thread of this process for realtime mode as ``plan`` says; return
    what was done (for the log). Where the system refuses (no privilege, not Linux), the
    site keeps its ordinary scheduling and says so; the run goes on."""
    plan = plan or RealtimePlan()
    done: list[str] = []
    cpus_text = os.environ.get(CPUS_VARIABLE)
    if cpus_text:
        try:
            cpus = parse_cpus(cpus_text)
            for tid in _threads():
                os.sched_setaffinity(tid, cpus)
            done.append(f"CPUs {format_cpus(cpus)}")
        except (OSError, ValueError, AttributeError) as exc:
            log.warning("the site keeps its CPUs (%s)", exc)
    try:
        if tick_ns <= plan.fifo_max_tick_ns:
            priority = plan.priority(role)
            for tid in _threads():
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
            done.append(f"SCHED_FIFO {priority}")
        else:
            with open("/proc/self/autogroup", "w") as fh:
                fh.write(str(plan.group_niceness))
            done.append(f"group niceness {plan.group_niceness}")
    except (OSError, AttributeError) as exc:
        log.warning("the site keeps its ordinary scheduling (%s)", exc)
    return ", ".join(done) or "ordinary scheduling"


class RealtimeClock:
    """A realtime site's lateness: each tick's start against the wall clock, each message's
    application against its due time; reported once per communication step.

    A tick that starts more than one tick period late misses its deadline. A site more
    than ``max_late_ms`` behind the wall clock logs a warning (once, and again when it
    falls further behind by as much again).
    """

    def __init__(self, tick_ns: int, max_late_ms: float, role: str) -> None:
        self.tick_ns = tick_ns
        self.max_late_ms = max_late_ms
        self.role = role
        self.missed_total = 0
        self._warned_ms = 0.0
        self._reset()

    def _reset(self) -> None:
        self._late_ms: list[float] = []
        self._missed = 0
        self._delivery_late_ms = 0.0

    def tick(self, late_ns: int) -> None:
        """A tick starts ``late_ns`` after its wall-clock time."""
        late_ms = late_ns / NS_PER_MS
        self._late_ms.append(late_ms)
        if late_ns > self.tick_ns:
            self._missed += 1
            self.missed_total += 1
        if late_ms > self.max_late_ms and late_ms > 2 * self._warned_ms:
            self._warned_ms = late_ms
            log.warning(
                "the %s site is %.1f ms behind the wall clock (max_late_ms %g; %d ticks "
                "missed so far)",
                self.role,
                late_ms,
                self.max_late_ms,
                self.missed_total,
            )

    def delivered(self, late_ns: int) -> None:
        """A message took effect ``late_ns`` after its due time (<= 0: on time)."""
        self._delivery_late_ms = max(self._delivery_late_ms, late_ns / NS_PER_MS)

    def take(self, samples: dict[str, list[float]]) -> dict[str, float]:
        """The step's lateness as timing values; each tick's lateness goes into
        ``samples["late_ms"]``."""
        samples.setdefault("late_ms", []).extend(self._late_ms)
        out = {
            "late_ms_max": max(self._late_ms, default=0.0),
            "deadlines_missed": float(self._missed),
            "delivery_late_ms_max": self._delivery_late_ms,
        }
        self._reset()
        return out
