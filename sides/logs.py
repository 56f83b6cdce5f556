"""Logging for processes: every line says its level, its site and the simulated time."""

from __future__ import annotations

import logging
import sys

#: The format of every telewalk log line.
LOG_FORMAT = "%(asctime)s %(levelname)-7s [%(site)s t=%(sim_s)9.3f s] %(name)s: %(message)s"


class SimTimeFilter(logging.Filter):
    """Stamps records with the site name and the site's current simulated time."""

    def __init__(self, site: str) -> None:
        super().__init__()
        self.site = site
        self.sim_ns = 0

    def filter(self, record: logging.LogRecord) -> bool:
        if not hasattr(record, "site"):
            record.site = self.site
        if not hasattr(record, "sim_s"):
            record.sim_s = self.sim_ns * 1e-9
        return True


_stamp = SimTimeFilter("-")


def set_sim_time(t_ns: int) -> None:
    """Set the simulated time that this process's log lines show."""
    _stamp.sim_ns = t_ns


def setup_logging(site: str, level: str | int = "INFO") -> SimTimeFilter:
    """Configure the root logger for a process; returns the filter that holds the sim time."""
    stamp = _stamp
    stamp.site = site
    handler = logging.StreamHandler(sys.stderr)
    handler.addFilter(stamp)
    handler.setFormatter(logging.Formatter(LOG_FORMAT, datefmt="%H:%M:%S"))
    root = logging.getLogger()
    for old in list(root.handlers):
        root.removeHandler(old)
    root.addHandler(handler)
    root.setLevel(level)
    return stamp
