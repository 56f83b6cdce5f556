"""The sites of a run: started or awaited, watched while the run goes, stopped at its end.

A local site is a child process (:mod:`orchestrator.launch`); an attached one is only
known by its liveliness tokens. A site says it is building its generated code with a
``building`` token and that it is up with its ``alive`` token; a lost site, a dead process
or one that never comes up fails the run, named, with its exit status and log tail.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable

from orchestrator.launch import SiteProcess, launch_local, site_listen_endpoints
from orchestrator.options import RunFailedError, RunOptions
from sides.bus.session import BusConfig
from sides.realtime import cpu_partition, format_cpus
from sides.registry import ROLES

log = logging.getLogger("orchestrator.run")  # the run's one logger, in every module

#: How often the orchestrator says which sites are still building their generated code.
BUILD_PROGRESS_PERIOD_S = 10.0
#: How long a lost site's process may take to be reaped, for its exit status in the error.
EXIT_STATUS_WAIT_S = 0.3
#: How often a lost site's process is checked while it is being reaped.
REAP_POLL_S = 0.001


class RunSites:
    """Every site of one run, and what the orchestrator knows of each."""

    def __init__(self, opts: RunOptions, run_id: str) -> None:
        self.opts = opts
        self.run_id = run_id
        self.processes: dict[str, SiteProcess] = {}
        self.alive: set[str] = set()
        self.building: set[str] = set()  # sites whose ``building`` token is up
        self.built: set[str] = set()  # sites whose ``building`` token came and went

    def start(self, bus: BusConfig) -> None:
        """Launch the local sites (on their own CPUs in realtime mode); await the others."""
        scenario = self.opts.scenario
        connect = [e.replace("0.0.0.0", "127.0.0.1") for e in bus.listen]
        local = [
            role
            for role in ROLES
            if role not in self.opts.attach and getattr(scenario.launch, role) == "local"
        ]
        cpus: dict[str, set[int]] = {}
        if scenario.mode == "realtime" and hasattr(os, "sched_getaffinity"):
            cpus = cpu_partition(local, os.sched_getaffinity(0))
            if cpus:
                log.info(
                    "realtime CPUs: %s",
                    ", ".join(f"{r} {format_cpus(c)}" for r, c in cpus.items()),
                )
        for role in ROLES:
            if role in self.opts.attach or getattr(scenario.launch, role) == "attach":
                self.processes[role] = SiteProcess(role, None, None)
                log.info("waiting for the %s site to attach (run id %s)", role, self.run_id)
            else:
                self.processes[role] = launch_local(
                    role,
                    self.run_id,
                    connect,
                    site_listen_endpoints(bus.listen),
                    self.opts.out_dir / "logs",
                    self.opts.log_level,
                    cpus.get(role),
                )

    def wait_until_up(self, poll: Callable[[], object]) -> None:
        """Wait until every site's liveliness token is up, handling the bus with ``poll``.

        A site that says it is building its generated code (its ``building`` token) is
        waited for without a timeout, for as long as it lives: a first run on a cold build
        cache takes as long as the compiler does. Every other site must be up within
        ``start_timeout_s`` of the start, or of the end of its build; a local site whose
        process dies is reported at once (the queue's poll checks the processes).
        """
        start = time.monotonic()
        deadline = dict.fromkeys(ROLES, start + self.opts.start_timeout_s)
        shown = start
        while not all(role in self.alive for role in ROLES):
            now = time.monotonic()
            for role in ROLES:
                if role in self.building:
                    deadline[role] = now + self.opts.start_timeout_s
            late = [r for r in ROLES if r not in self.alive and now > deadline[r]]
            if late:
                raise RunFailedError(
                    f"site(s) {', '.join(late)} did not come up within "
                    f"{self.opts.start_timeout_s:.0f} s (run id {self.run_id})"
                )
            if self.building and now - shown > BUILD_PROGRESS_PERIOD_S:
                shown = now
                log.info(
                    "waiting for %s: building generated code (%.0f s so far)",
                    ", ".join(sorted(self.building)),
                    now - start,
                )
            poll()
        log.info("all sites are up: %s", ", ".join(ROLES))

    def on_building(self, tag: str, role: str) -> None:
        """A site's ``building`` token came (``building``) or went (``built``)."""
        if tag == "building":
            self.building.add(role)
            log.info("the %s site is building its generated code", role)
        else:
            self.building.discard(role)
            self.built.add(role)

    def on_liveliness(self, tag: str, role: str) -> None:
        """A liveliness token came (``up``) or went (``down``); a site that was up and is
        gone fails the run."""
        if tag == "up":
            self.alive.add(role)
        elif role in self.alive:
            self.alive.discard(role)
            if role in ROLES:
                raise RunFailedError(self.disappeared(role))

    def check_processes(self) -> None:
        """Fail the run if a local site's process has ended."""
        for role, site in self.processes.items():
            code = site.exit_code()
            if code is not None:
                how = f"was killed by signal {-code}" if code < 0 else f"exited with code {code}"
                # (A killed site's building token may vanish before its exit is seen.)
                building = role in self.building or (role in self.built and role not in self.alive)
                when = " while building its generated code" if building else ""
                raise RunFailedError(
                    f"the {role} site {how}{when}"
                    + (f"; its log ends with:\n{site.log_tail()}" if site.log_tail() else "")
                )

    def disappeared(self, role: str) -> str:
        """Why a site's liveliness token is gone, with its exit status if it is local (a
        process that died takes a moment to be reaped after its token vanishes)."""
        reason = f"the {role} site disappeared (its liveliness token is gone)"
        site = self.processes.get(role)
        if site is None or not site.local:
            return reason
        deadline = time.monotonic() + EXIT_STATUS_WAIT_S
        while (code := site.exit_code()) is None and time.monotonic() < deadline:
            time.sleep(REAP_POLL_S)
        if code is None:
            return reason
        how = f"killed by signal {-code}" if code < 0 else f"exited with code {code}"
        tail = site.log_tail()
        return f"{reason}: it {how}" + (f"; its log ends with:\n{tail}" if tail else "")

    def stop(self) -> None:
        """Let every local site exit (after the end or abort it was sent), or end it."""
        for role, site in self.processes.items():
            # A site that is up listens to the run's events (the end or abort it was sent);
            # one that is still building does not, and has nothing to keep.
            site.stop(self.opts.stop_timeout_s, listening=role in self.alive)
