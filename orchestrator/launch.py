"""Starting the site processes of a run, or finding the ones already running elsewhere.

Local sites are child processes (``python -m orchestrator.cli site ROLE``)
that connect to the orchestrator's endpoint and fetch the scenario from its
``config`` queryable, exactly as a site started by hand on another machine
does; their output goes to ``DIR/logs/<role>.log``. Attached sites are only
watched: their liveliness tokens say they are there.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from sides.bus.session import LOCAL_LISTEN
from sides.realtime import CPUS_VARIABLE, format_cpus

log = logging.getLogger(__name__)

#: Lines of a failed site's log shown in the orchestrator's error message.
LOG_TAIL_LINES = 15


@dataclass
class SiteProcess:
    """A site of the run: a local child process, or one attached from elsewhere (no process)."""

    role: str
    process: subprocess.Popen[bytes] | None
    log_path: Path | None

    @property
    def local(self) -> bool:
        """Whether the orchestrator started (and so must stop) this site."""
        return self.process is not None

    def exit_code(self) -> int | None:
        """The exit code of a local site that has ended, else None."""
        return None if self.process is None else self.process.poll()

    def log_tail(self) -> str:
        """The last lines of a local site's log (empty for attached sites)."""
        if self.log_path is None or not self.log_path.is_file():
            return ""
        lines = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(lines[-LOG_TAIL_LINES:])

    def stop(self, timeout_s: float, *, listening: bool = True) -> None:
        """Wait for a local site to exit; terminate, then kill it if it does not. A site
        that is not ``listening`` yet (still building: it has not subscribed to the run's
        events, so it cannot hear the abort) is terminated at once."""
        if self.process is None:
            return
        if listening:
            try:
                self.process.wait(timeout=timeout_s)
                return
            except subprocess.TimeoutExpired:
                log.warning(
                    "%s site did not exit within %.1f s: terminating it", self.role, timeout_s
                )
        elif self.process.poll() is None:
            log.info("%s site is still building: terminating it", self.role)
        self.process.terminate()
        try:
            self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            log.warning("%s site ignored SIGTERM: killing it", self.role)
            self.process.kill()
            self.process.wait()


def site_listen_endpoints(orchestrator_listen: list[str]) -> list[str]:
    """Where a local site listens: on the orchestrator's interfaces, with an OS-chosen port.

    A site started elsewhere learns the local sites' endpoints by gossip and
    connects to them directly, so they must be on an interface it can reach:
    loopback for a local run, the orchestrator's own (or all) interfaces for a
    run over several machines.
    """
    out = []
    for endpoint in orchestrator_listen:
        proto, sep, address = endpoint.partition("/")
        host = address.rsplit(":", 1)[0] if ":" in address else address
        if sep and proto in ("tcp", "udp", "tls", "quic") and host:
            out.append(f"{proto}/{host}:0")
    return out or [LOCAL_LISTEN]


def launch_local(
    role: str,
    run_id: str,
    connect: list[str],
    listen: list[str],
    log_dir: Path,
    log_level: str,
    cpus: set[int] | None = None,
) -> SiteProcess:
    """Start ``role`` as a child process that joins run ``run_id`` through ``connect``
    (in realtime mode on ``cpus``, when given: :func:`sides.realtime.cpu_partition`)."""
    log_dir.mkdir(parents=True, exist_ok=True)
    log_path = log_dir / f"{role}.log"
    cmd = [sys.executable, "-m", "orchestrator.cli", "--log-level", log_level]
    cmd += ["site", role, "--run-id", run_id]
    for endpoint in listen:
        cmd += ["--listen", endpoint]
    for endpoint in connect:
        cmd += ["--connect", endpoint]
    with log_path.open("wb") as out:
        # A session of its own: a Ctrl-C in the terminal reaches the orchestrator only,
        # which stops the sites through the bus in a safe state.
        env = dict(os.environ)
        if cpus:
            env[CPUS_VARIABLE] = format_cpus(cpus)
        process = subprocess.Popen(
            cmd,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
    log.info("started %s site (pid %d), log %s", role, process.pid, log_path)
    return SiteProcess(role, process, log_path)
