"""``telewalk run``: one scenario, from launch to report (DESIGN.md §2–§4).

The orchestrator joins the bus, serves the scenario on ``config``, starts the
local sites (or waits for attached ones' liveliness tokens), drives simulated
time — lockstep grants, or the realtime start epoch — fires the scenario's
events, records every topic, watches liveliness, and writes ``run.mcap``,
``metrics.json`` and ``tracking.png``.

Exit codes (DESIGN.md §4): 0 the run completed, 1 it ran but failed (a lost
site, a step that never completed, an interruption, a fall), 2 bad input.

The parts: :mod:`orchestrator.options` (what is asked, how it fails),
:mod:`orchestrator.sites` (the site processes), :mod:`orchestrator.hub` (the bus and
what the parts share), :mod:`orchestrator.lockstep_run` and
:mod:`orchestrator.realtime_run` (the two ways of driving time); this module runs them
in order and writes the outputs.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
import time
import uuid
from typing import Any

from orchestrator.hub import RunHub
from orchestrator.lockstep_run import LockstepRun
from orchestrator.options import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_OK,
    RunFailedError,
    RunOptions,
)
from orchestrator.realtime_run import RealtimeRun
from orchestrator.recorder import Recorder, ViewSource, package_versions
from orchestrator.replay import REPLAYED_DEVICE, REPLAYED_ROBOT
from orchestrator.report import write_outputs
from sides.bus.session import BusConfig, BusError, free_tcp_port, open_session
from sides.runtime import GIL_SWITCH_INTERVAL_S, install_stop_handlers, restore_signal_handlers
from sides.units import NS_PER_S

log = logging.getLogger("orchestrator.run")  # the run's one logger, in every module

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAILED",
    "EXIT_OK",
    "Orchestrator",
    "RunFailedError",
    "RunOptions",
    "run_scenario",
]


class Orchestrator:
    """One run of one scenario. Use :meth:`run`."""

    def __init__(self, opts: RunOptions) -> None:
        self.opts = opts
        self.scenario = opts.scenario
        self.run_id = opts.run_id or f"{self.scenario.name}-{uuid.uuid4().hex[:8]}"
        self.hub = RunHub(opts, self.run_id)
        self.driver = (
            LockstepRun(self.hub) if self.scenario.mode == "lockstep" else RealtimeRun(self.hub)
        )

    def _bus_config(self) -> BusConfig:
        if self.opts.bus is not None and (self.opts.bus.listen or self.opts.bus.config_file):
            return self.opts.bus
        base = self.opts.bus or BusConfig()
        port = free_tcp_port()
        return base.model_copy(update={"listen": [f"tcp/127.0.0.1:{port}"]})

    def run(self) -> int:
        """Run the scenario; returns the exit code."""
        hub = self.hub
        out = self.opts.out_dir
        bus = self._bus_config()
        try:
            hub.session = session = open_session(bus)
        except BusError as exc:
            log.error("%s", exc)
            return EXIT_BAD_INPUT
        out.mkdir(parents=True, exist_ok=True)
        hub.recorder = recorder = Recorder(
            out / "run.mcap", self._metadata(bus), view_sources=self._view_sources()
        )
        hub.wall_start = time.perf_counter()
        outcome, failure = "completed", ""
        previous = install_stop_handlers(
            lambda s: hub.interrupt(f"interrupted by {signal.Signals(s).name}")
        )
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        try:
            with hub.subscribed():
                try:
                    hub.sites.start(bus)
                    hub.sites.wait_until_up(hub.poll)
                    hub.wall_start = time.perf_counter()
                    self.driver.run()
                    hub.finish("end", "the run completed")
                except RunFailedError as exc:
                    outcome, failure = "failed", str(exc)
                    log.error("%s", exc)
                    hub.finish("abort", failure)
                    try:
                        self.driver.salvage()
                    except Exception:  # a bug here must not cost the outputs: logged in full
                        log.exception("recording the failed run's last steps failed")
                except Exception as exc:  # a bug must still stop the sites safely (logged in full)
                    outcome, failure = "failed", f"internal error: {exc!r}"
                    log.exception("the orchestrator failed")
                    hub.finish("abort", failure)
        finally:
            restore_signal_handlers(previous)
            wall_s = time.perf_counter() - hub.wall_start
            hub.sites.stop()
            session.close()
            recorder.add_metadata(
                "outcome",
                {
                    "outcome": outcome,
                    "failure": failure,
                    "sim_time_s": repr(hub.sim_ns / NS_PER_S),
                    "wall_time_s": repr(wall_s),
                    "rejected_messages": json.dumps(hub.rejected()),
                    "unaccounted_messages": str(hub.collector.unaccounted()),
                },
            )
            recorder.close()
        metrics = write_outputs(out / "run.mcap", out)
        fell = metrics.get("fell") is True
        if outcome == "completed" and not fell:
            log.info("run %s completed: %s", self.run_id, _summary(metrics))
            return EXIT_OK
        if fell:
            log.error("the robot fell")
        return EXIT_FAILED

    def _view_sources(self) -> list[ViewSource]:
        """The robot and the device as Foxglove scenes (:mod:`orchestrator.scene`), their
        models loaded now, before the run; none for the sites without a model to show, which
        leave MuJoCo unimported."""
        robot, device = str(self.scenario.slave.robot), str(self.scenario.master.device)
        if robot != REPLAYED_ROBOT and device != REPLAYED_DEVICE:
            return []
        from orchestrator.scene import site_scenes

        return list(site_scenes(robot, device))

    def _metadata(self, bus: BusConfig) -> dict[str, dict[str, str]]:
        meta = {
            "scenario": {
                "name": self.scenario.name,
                "text": self.opts.scenario_text,
                "effective": json.dumps(self.scenario.to_data(), sort_keys=True),
            },
            "run": {
                "run_id": self.run_id,
                "seed": str(self.scenario.seed),
                "mode": self.scenario.mode,
                "step_ms": str(self.scenario.step_ms),
                "attached": ",".join(self.opts.attach),
            },
            "versions": package_versions(),
        }
        meta.update(self.opts.extra_metadata)
        return meta


def _summary(metrics: dict[str, Any]) -> str:
    names = (
        "sim_time_s",
        "realtime_factor",
        "ee_tracking_rms_m",
        "loss_measured",
        "rtt_measured_ms",
    )
    parts = []
    for k in names:
        v = metrics.get(k)
        parts.append(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}")
    return ", ".join(parts)


def run_scenario(opts: RunOptions) -> int:
    """Run one scenario as ``opts`` says; returns the exit code of DESIGN.md §4."""
    return Orchestrator(opts).run()
