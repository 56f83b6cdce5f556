"""The participant lifecycle every site shares (DESIGN.md §2).

A site process is a :class:`Runtime` around one :class:`Participant`:

1. join the bus, fetch the scenario from the orchestrator's ``config``
   queryable (the same path whether the orchestrator launched the site or the
   site was started by hand on another machine), declare ``alive/<site>``;
2. **lockstep**: on grant k, wait for what step k needs (the network's
   delivery batch k, or for the network the other sites' step-k output, known
   complete from the counts in their *done* reports), let the participant
   advance from t to t + h, publish what it produced, then report *done* with
   the count of messages published per key;
   **realtime**: pace the same steps to the wall clock from the start epoch
   the orchestrator announces;
3. stop cleanly on the ``end`` event, and in a safe state on ``abort``, on
   SIGINT/SIGTERM or when the orchestrator's liveliness token disappears.

Samples from Zenoh go through one queue: subscriber callbacks only enqueue
bytes, they never block and never call back into Zenoh.

The modules: ``participant`` (what a site implements and is handed), ``process``
(process-wide settings: threads, signals, the GIL), ``site_bus`` (the queue, the
publishers, the *done* counts), ``loop`` (what both modes share around a step),
``lockstep_loop`` and ``realtime_loop`` (the two main loops), ``lifecycle`` (the
process from start to exit). Sites import what they need from here.
"""

from sides.runtime.lifecycle import DEFAULT_CONFIG_TIMEOUT_S, Runtime, fetch_scenario
from sides.runtime.lockstep_loop import BlockingWaits, LockstepLoop
from sides.runtime.loop import POLL_S, SiteLoop
from sides.runtime.participant import Inbound, Outbox, Participant, SiteContext, Ticker
from sides.runtime.process import (
    EXIT_BAD_INPUT,
    GIL_SWITCH_INTERVAL_S,
    NATIVE_THREAD_VARIABLES,
    SignalHandler,
    SiteError,
    direct_callback,
    install_stop_handlers,
    limit_native_threads,
    restore_signal_handlers,
)
from sides.runtime.realtime_loop import START_PHASE, RealtimeLoop
from sides.runtime.site_bus import CONTROL_KEYS, SiteBus, ordered

__all__ = [
    "CONTROL_KEYS",
    "DEFAULT_CONFIG_TIMEOUT_S",
    "EXIT_BAD_INPUT",
    "GIL_SWITCH_INTERVAL_S",
    "NATIVE_THREAD_VARIABLES",
    "POLL_S",
    "START_PHASE",
    "BlockingWaits",
    "Inbound",
    "LockstepLoop",
    "Outbox",
    "Participant",
    "RealtimeLoop",
    "Runtime",
    "SignalHandler",
    "SiteBus",
    "SiteContext",
    "SiteError",
    "SiteLoop",
    "Ticker",
    "direct_callback",
    "fetch_scenario",
    "install_stop_handlers",
    "limit_native_threads",
    "ordered",
    "restore_signal_handlers",
]
