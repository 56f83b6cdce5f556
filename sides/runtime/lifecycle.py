"""A site process from start to exit: join the bus, fetch the scenario, build, run, stop.

The same path whether the orchestrator launched the site or the site was started by hand
on another machine: the scenario comes from the orchestrator's ``config`` queryable.
"""

from __future__ import annotations

import gc
import json
import logging
import signal
import sys
import time
from typing import Any

import zenoh

from sides.bus import keys
from sides.bus.messages import Decoder
from sides.bus.session import BusConfig, BusError, open_session
from sides.runtime.lockstep_loop import LockstepLoop
from sides.runtime.loop import POLL_S, SiteLoop
from sides.runtime.participant import Outbox, Participant, SiteContext
from sides.runtime.process import (
    EXIT_BAD_INPUT,
    GIL_SWITCH_INTERVAL_S,
    SiteError,
    install_stop_handlers,
    restore_signal_handlers,
)
from sides.runtime.realtime_loop import RealtimeLoop
from sides.runtime.site_bus import SiteBus

log = logging.getLogger("sides.runtime")  # the runtime's one logger, in every module

#: How long a site waits for the orchestrator's scenario before it gives up.
DEFAULT_CONFIG_TIMEOUT_S = 60.0


def fetch_scenario(
    session: zenoh.Session, space: keys.KeySpace, timeout_s: float
) -> dict[str, Any]:
    """Ask the orchestrator's ``config`` queryable for the run's configuration.

    Returns the decoded JSON document (``{"scenario": {...}, "run_id": ...}``).
    Retries until ``timeout_s`` has passed, then raises :class:`SiteError`.
    """
    deadline = time.monotonic() + timeout_s
    key = space.key(keys.CONFIG)
    while time.monotonic() < deadline:
        for reply in session.get(key, timeout=1.0):
            if reply.ok is None:
                continue
            try:
                doc = json.loads(reply.ok.payload.to_bytes())
            except ValueError as exc:
                raise SiteError(f"the orchestrator's config on {key} is not JSON: {exc}") from exc
            if not isinstance(doc, dict) or "scenario" not in doc:
                raise SiteError(f"the orchestrator's config on {key} has no scenario")
            return doc
        time.sleep(POLL_S)
    raise SiteError(
        f"no orchestrator answered on {key} within {timeout_s:.0f} s "
        "(is `telewalk run` started with the same --run-id and reachable endpoints?)"
    )


class Runtime:
    """Runs one participant through a whole run; see the package docstring."""

    def __init__(
        self,
        role: str,
        bus: BusConfig,
        run_id: str,
        *,
        config_timeout_s: float = DEFAULT_CONFIG_TIMEOUT_S,
    ) -> None:
        self.role = role
        self.bus = bus
        self.space = keys.KeySpace(run_id)
        self.config_timeout_s = config_timeout_s
        self.decoder = Decoder()
        self.site_bus = SiteBus(role, self.space)
        self.participant: Participant | None = None

    def request_stop(self, reason: str) -> None:
        """Ask the main loop to stop the site in a safe state (thread- and signal-safe)."""
        self.site_bus.request_stop(reason)

    def run(self) -> int:
        """Run the site until the run ends; returns the process exit code (0 ok, 1 failed)."""
        try:
            self.site_bus.session = session = open_session(self.bus)
        except BusError as exc:
            log.error("%s", exc)
            return EXIT_BAD_INPUT
        try:
            # From the bus on, the site is building: it imports its modules (MuJoCo, CasADi:
            # seconds on a loaded machine), fetches the scenario and builds its generated code
            # (FMUs, solvers: a minute on a cold cache). The token tells the orchestrator to
            # wait for it, with no timeout, for as long as the token (the process) lives.
            building = session.liveliness().declare_token(self.space.key(keys.building(self.role)))
            began = time.perf_counter()
            try:
                from sides.registry import site_class, validation_context, variant_for
                from sides.scenario import Scenario  # the schema every process shares

                doc = fetch_scenario(session, self.space, self.config_timeout_s)
                scenario = Scenario.model_validate_json(
                    json.dumps(doc["scenario"]), context=validation_context()
                )
                cls = site_class(self.role, variant_for(self.role, scenario))
                ctx = SiteContext(
                    role=self.role,
                    scenario=scenario,
                    outbox=Outbox(),
                    log=logging.getLogger(cls.__module__),
                )
                log.info("%s site: building %s (its generated code)", self.role, cls.__name__)
                self.participant = cls(ctx)
            finally:
                building.undeclare()
            log.info("%s site built in %.1f s", self.role, time.perf_counter() - began)
            # Everything made so far (models, solvers, the scenario) lives for the whole run:
            # moved out of the collector's generations, a collection no longer walks it, and
            # the pauses it makes inside a control tick stay short.
            gc.collect()
            gc.freeze()
            log.info("%s site %s ready for run %s", self.role, cls.__name__, self.space.run_id)
            loop: SiteLoop = (LockstepLoop if scenario.mode == "lockstep" else RealtimeLoop)(
                self.participant, self.site_bus, self.decoder
            )
            subscriptions = self.site_bus.subscribe(cls)
            token = session.liveliness().declare_token(self.space.key(keys.alive(self.role)))
            previous = install_stop_handlers(
                lambda s: self.request_stop(f"signal {signal.Signals(s).name}")
            )
            sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
            try:
                return loop.run()
            except Exception as exc:  # a bug in a participant: stop safely, say why, exit 1
                log.exception("the %s site failed", self.role)
                return loop.abort(f"internal error: {exc!r}")
            finally:
                restore_signal_handlers(previous)
                token.undeclare()
                for sub in subscriptions:
                    sub.undeclare()
        except SiteError as exc:
            log.error("%s", exc)
            return 1
        finally:
            session.close()
