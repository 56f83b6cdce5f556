"""How a run is asked for, how it can fail, and the exit codes it ends with (DESIGN.md §4)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from sides.bus.session import BusConfig
from sides.scenario import Scenario

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


@dataclass
class RunOptions:
    """How to run a scenario; the CLI fills it from its flags."""

    scenario: Scenario
    scenario_text: str
    out_dir: Path
    attach: tuple[str, ...] = ()
    bus: BusConfig | None = None
    run_id: str | None = None
    progress: bool = True
    log_level: str = "INFO"
    #: A step that does not complete within this wall time fails the run.
    step_timeout_s: float = 30.0
    #: How long to wait for every site's liveliness token at the start.
    start_timeout_s: float = 60.0
    #: How long local sites get to exit after the end or an abort.
    stop_timeout_s: float = 10.0
    #: Lead time between announcing a realtime start and the start itself.
    realtime_lead_s: float = 0.5
    extra_metadata: dict[str, dict[str, str]] = field(default_factory=dict)


class RunFailedError(RuntimeError):
    """The run cannot go on; the message names the site or step and why."""
