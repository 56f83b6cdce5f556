"""The scenario as a whole, format v1 (DESIGN.md §3): its top-level fields, the checks across
sections (the lockstep delay bound, the events applied in the state they land in) and the
run's time arithmetic (steps, lookahead).

:func:`validate_scenario` validates plain data into a :class:`Scenario` or raises
:class:`~sides.scenario.errors.ScenarioError` with every problem at once; the YAML loader
(:mod:`sides.scenario.loader`) adds the line of each. The available master devices and
robots come from the validation context (:mod:`sides.scenario.context`).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import (
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from sides.scenario.context import SKIP_EVENT_CHECK, carried
from sides.scenario.errors import (
    LineOf,
    Problem,
    ScenarioError,
    fmt,
    problem,
    raise_problems,
    show,
    translate,
)
from sides.scenario.overrides import apply_changes, fixed_path, resolve
from sides.scenario.sections import (
    TOLERANCE_MS,
    Block,
    Event,
    Launch,
    LinkDirection,
    Master,
    Network,
    Realtime,
    Slave,
)

__all__ = ["NAME_PATTERN", "SCHEMA_ID", "Scenario", "validate_scenario"]

SCHEMA_ID = "telewalk/scenario/v1"
"""The value of the ``schema`` field of a version-1 scenario."""

NAME_PATTERN = r"^[a-z0-9][a-z0-9._-]*$"
"""What a scenario's ``name`` may be (it names the run and its output folder)."""


class Scenario(Block):
    """A telewalk scenario, format version 1 (DESIGN.md §3)."""

    schema_id: Literal["telewalk/scenario/v1"] = Field(
        alias="schema", description="Format and version of this file: telewalk/scenario/v1."
    )
    name: str = Field(
        pattern=NAME_PATTERN,
        description="Short name of the scenario: lower-case letters, digits, '.', '_', '-'.",
    )
    duration_s: float = Field(gt=0, description="Simulated duration of the run, s.")
    seed: int = Field(ge=0, description="Seed of every random draw (link jitter and loss, …).")
    mode: Literal["lockstep", "realtime"] = Field(
        "lockstep",
        description="lockstep: the orchestrator steps simulated time (exact, repeatable); "
        "realtime: each process paces itself to the wall clock.",
    )
    step_ms: int = Field(
        20,
        gt=0,
        description="Communication step h of lockstep mode, a whole number of ms "
        "(the sites' physics runs at 1 ms).",
    )
    lookahead: bool = Field(
        True,
        description="lockstep: let a site run ahead of the others by as many steps as no "
        "message can be due for it yet, floor(d_min / step_ms) with d_min the smallest "
        "one-way delay of the run (delay_ms - 3*jitter_ms, events included); the recording "
        "is the same as without it. false: the sites meet every step.",
    )
    realtime: Realtime = Field(
        default_factory=Realtime, description="Realtime mode's deadlines (ignored in lockstep)."
    )
    coupling: Literal["end_effector", "posture_reflecting"] = Field(
        "end_effector",
        description="Master–slave coupling: end_effector (paper Fig. 2); posture_reflecting "
        "(Fig. 3) is not available in this version.",
    )
    launch: Launch = Field(default_factory=Launch, description="How each site is started.")
    network: Network = Field(default_factory=Network, description="The emulated link.")
    master: Master = Field(
        default_factory=dict, validate_default=True, description="The master site."
    )
    slave: Slave = Field(default_factory=dict, validate_default=True, description="The slave site.")
    events: list[Event] = Field(
        default_factory=list, description="Time-triggered changes of run-time parameters."
    )

    _source_text: str | None = PrivateAttr(default=None)
    #: The validation context this scenario was validated with (sides.scenario.context),
    #: reused when its events and overrides make new states of the same run.
    _context: dict[str, Any] | None = PrivateAttr(default=None)
    #: d_min of the whole run, carried from the scenario as loaded into every state its
    #: events make (a later state alone no longer knows the delays before its events).
    _run_smallest_delay_ms: float | None = PrivateAttr(default=None)

    @field_validator("step_ms", mode="before")
    @classmethod
    def _whole_milliseconds(cls, value: Any) -> Any:
        if isinstance(value, float) and math.isfinite(value):
            if value.is_integer():
                return int(value)
            raise problem(
                f"got {value!r}; expected a whole number of milliseconds "
                "(the sites' physics runs at 1 ms)"
            )
        return value

    @field_validator("coupling")
    @classmethod
    def _coupling_available(cls, coupling: str) -> str:
        if coupling != "end_effector":
            raise problem(
                f"coupling {coupling!r} is not available in this version (available: end_effector)"
            )
        return coupling

    @field_validator("events")
    @classmethod
    def _event_paths(cls, events: list[Event]) -> list[Event]:
        # What can be checked without the rest of the scenario, so that it is reported even
        # when other fields are wrong; the values are checked by _whole_scenario.
        problems: list[Problem] = []
        for i, event in enumerate(events):
            for path, value in event.set.items():
                why = fixed_path(path) or resolve(Scenario, None, path)[1]
                if why:
                    problems.append(((i, "set", path), why, value))
        raise_problems("events", problems)
        return events

    @model_validator(mode="after")
    def _whole_scenario(self, info: ValidationInfo) -> Scenario:
        problems: list[Problem] = []
        if self.mode == "lockstep":
            for direction in ("master_to_slave", "slave_to_master"):
                link: LinkDirection = getattr(self.network, direction)
                smallest = link.delay_ms - 3 * link.jitter_ms
                if smallest < self.step_ms - TOLERANCE_MS:
                    problems.append(
                        (
                            ("network", direction),
                            f"delay_ms={fmt(link.delay_ms)} and jitter_ms={fmt(link.jitter_ms)} "
                            f"give a smallest one-way delay (delay_ms - 3*jitter_ms) of "
                            f"{fmt(smallest)} ms, less than step_ms={self.step_ms}: in lockstep "
                            "mode it must be at least step_ms, so every message is delivered in "
                            "the step that contains its due time; the smallest allowed delay_ms "
                            f"is {fmt(self.step_ms + 3 * link.jitter_ms)} "
                            "(or use mode: realtime)",
                            None,
                        )
                    )
        for i, event in enumerate(self.events):
            if event.t > self.duration_s:
                problems.append(
                    (
                        ("events", i, "t"),
                        f"got {event.t!r}; expected a time <= duration_s = {self.duration_s!r}",
                        event.t,
                    )
                )
        # Kept for the re-validations of this run (events, overrides): the same variants.
        self._context = carried(info.context)
        skip = bool(info.context and info.context.get(SKIP_EVENT_CHECK))
        if self.events and not skip:
            # Apply the events in time order (file order for equal times) to a copy without
            # events and re-validate after each, so a value is checked in the state it lands in.
            state = self.model_dump(by_alias=True)
            state["events"] = []
            order = sorted(range(len(self.events)), key=lambda j: self.events[j].t)
            base_ok = not problems
            for i in order:
                new_state, errors = apply_changes(
                    Scenario, state, self.events[i].set, revalidate=base_ok, context=self._context
                )
                for rel_loc, message, value in errors:
                    problems.append((("events", i, "set", *rel_loc), message, value))
                if not errors:
                    state = new_state
        raise_problems("Scenario", problems)
        return self

    # ---- time ------------------------------------------------------------------------------

    @property
    def step_ns(self) -> int:
        """The communication step h in integer nanoseconds."""
        return self.step_ms * 1_000_000

    @property
    def duration_ns(self) -> int:
        """The simulated duration in integer nanoseconds."""
        return round(self.duration_s * 1e9)

    @property
    def n_steps(self) -> int:
        """Number of lockstep steps: ceil(duration / h)."""
        return -(-self.duration_ns // self.step_ns)

    def step_of(self, t_s: float) -> int:
        """The step k whose interval [k·h, (k+1)·h) holds time ``t_s`` (t = duration: the last)."""
        k = round(t_s * 1e9) // self.step_ns
        return max(0, min(k, self.n_steps - 1))

    def events_in_step(self, k: int) -> list[Event]:
        """The events whose t falls in [k·h, (k+1)·h), in file order (t = duration_s falls in
        the last step)."""
        return [event for event in self.events if self.step_of(event.t) == k]

    @property
    def smallest_delay_ms(self) -> float:
        """d_min: the smallest one-way delay any message of the run can have, ms.

        The jitter is a normal truncated at ±3σ, so a message is never due sooner than
        ``delay_ms - 3*jitter_ms`` after it is sent; the minimum runs over both directions
        and over the link as loaded and after each event (in time order), since an event
        may shorten the delay mid-run. A state made by :meth:`apply_set` keeps the value of
        the scenario it came from: the whole run's, not the rest of it.
        """
        if self._run_smallest_delay_ms is not None:
            return self._run_smallest_delay_ms
        states = [self]
        state = self
        for event in sorted(self.events, key=lambda e: e.t):
            state = state._with_changes(event.set)
            states.append(state)
        self._run_smallest_delay_ms = min(
            getattr(sc.network, direction).delay_ms - 3 * getattr(sc.network, direction).jitter_ms
            for sc in states
            for direction in ("master_to_slave", "slave_to_master")
        )
        return self._run_smallest_delay_ms

    @property
    def lookahead_steps(self) -> int:
        """L: how many steps ahead of step k the delivery batches are known in lockstep.

        A message sampled in step k (in [k·h, (k+1)·h)) is due no sooner than k·h + d_min,
        so in step k + ⌊d_min / h⌋ or later: once every site has reported step k, the
        batches up to step k + L are complete (conservative synchronization, after
        Chandy–Misra–Bryant). L = 1 is plain lockstep (DESIGN.md §2), which is also what
        ``lookahead: false`` runs.
        """
        if self.mode != "lockstep" or not self.lookahead:
            return 1
        return max(1, math.floor((self.smallest_delay_ms + TOLERANCE_MS) / self.step_ms))

    # ---- changes ---------------------------------------------------------------------------

    @property
    def source_text(self) -> str | None:
        """The YAML text this scenario was parsed from (None when built otherwise)."""
        return self._source_text

    def to_data(self) -> dict[str, Any]:
        """The scenario as plain data (field names as in the file)."""
        return self.model_dump(by_alias=True)

    def apply_set(self, changes: dict[str, Any]) -> Scenario:
        """A new validated scenario with ``changes`` (dotted path → value, as in an event's
        ``set``) applied.

        Raises:
            ScenarioError: a path that does not exist or cannot be changed at run time, or a
                value the scenario refuses.
        """
        if not isinstance(changes, dict) or not changes:
            raise ScenarioError([f"set: got {show(changes)}; expected a non-empty mapping"])
        changed = self._with_changes(changes)
        changed._run_smallest_delay_ms = self.smallest_delay_ms  # the whole run's, as loaded
        return changed

    def _with_changes(self, changes: dict[str, Any]) -> Scenario:
        """:meth:`apply_set` without carrying the run's d_min (which is computed from it)."""
        state, errors = apply_changes(
            Scenario, self.to_data(), changes, revalidate=True, context=self._context
        )
        if errors:
            raise ScenarioError([f"{loc[0] if loc else 'set'}: {msg}" for loc, msg, _ in errors])
        # The events were checked against the scenario as loaded; do not re-check them here.
        context = {**(self._context or {}), SKIP_EVENT_CHECK: True}
        return Scenario.model_validate(state, context=context)

    def with_overrides(self, *, mode: str | None = None, seed: int | None = None) -> Scenario:
        """A new validated scenario with the run mode and/or seed replaced (command-line
        overrides); None keeps the value.

        Raises:
            ScenarioError: when the result is invalid (e.g. lockstep with a too-short delay).
        """
        state = self.to_data()
        if mode is not None:
            state["mode"] = mode
        if seed is not None:
            state["seed"] = seed
        return validate_scenario(state, context=self._context)


def validate_scenario(
    data: Any,
    source: str | None = None,
    line_of: LineOf | None = None,
    *,
    context: dict[str, Any] | None = None,
) -> Scenario:
    """Validate plain ``data`` (a mapping of scenario fields) into a :class:`Scenario`.

    Args:
        data: the scenario as parsed (YAML, JSON, a dict).
        source: the file it came from, for the error.
        line_of: the source line of a field's location, when known.
        context: the validation context (:mod:`sides.scenario.context`): the variants
            ``master.device`` and ``slave.robot`` must name; None does not check them.

    Raises:
        ScenarioError: a top level that is not a mapping, or every schema problem.
    """
    if not isinstance(data, dict):
        kind = "nothing (an empty document)" if data is None else f"a {type(data).__name__}"
        raise ScenarioError(
            [f"top level: expected a mapping of scenario fields (schema, name, …), got {kind}"],
            source,
        )
    try:
        return Scenario.model_validate(data, context=context)
    except ValidationError as exc:
        raise ScenarioError(translate(exc, Scenario, line_of), source) from None
