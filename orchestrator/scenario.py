"""Scenario files, format v1 (DESIGN.md §3, contract).

A scenario is a YAML file that says everything a run needs: the link, the two
sites, the simulated humans and the time-triggered events. It is validated as
a whole before anything starts; every problem is reported at once, each naming
the field (dotted path, list indices as ``[i]``), the value given and what was
expected, and all of them raise :class:`ScenarioError` (the CLI exits 2).

A value that this version cannot run yet (``coupling: posture_reflecting``, a
``master.device`` or ``slave.robot`` not in :mod:`sides.registry`) is refused
the same way, never silently ignored.

Public API::

    load_scenario(path) -> Scenario
    load_scenario_text(path) -> (Scenario, text)   # the text goes to MCAP metadata
    parse_scenario(text, source="<string>") -> Scenario
    scenario_json_schema() -> dict
    Scenario.step_ns / duration_ns / n_steps / events_in_step(k)
    Scenario.apply_set({"dotted.path": value, ...}) -> Scenario
    Scenario.with_overrides(mode=..., seed=...) -> Scenario
    ScenarioError(problems)                         # .problems: list[str]

``python -m orchestrator.scenario --write-schema`` regenerates
``scenarios/schema/scenario-v1.schema.json``; ``python -m orchestrator.scenario
FILE...`` validates scenario files.
"""

from __future__ import annotations

import argparse
import copy
import difflib
import json
import math
import re
import sys
import types
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from sides import registry

__all__ = [
    "FIXED_PATHS",
    "LINK_KEYS",
    "SCHEMA_ID",
    "SCHEMA_PATH",
    "Admittance",
    "Cameras",
    "Collaborator",
    "Device1Dof",
    "Environment1Dof",
    "Event",
    "Gripper",
    "HandAdmittance",
    "Head",
    "Launch",
    "LinkDirection",
    "Master",
    "Network",
    "Operator",
    "PathPoint",
    "Scenario",
    "ScenarioError",
    "Slave",
    "Slave1Dof",
    "load_scenario",
    "load_scenario_text",
    "main",
    "parse_scenario",
    "scenario_json_schema",
]

SCHEMA_ID = "telewalk/scenario/v1"
"""The value of the ``schema`` field of a version-1 scenario."""

SCHEMA_URI = "urn:telewalk:scenario:v1"
"""The ``$id`` of the JSON Schema."""

SCHEMA_PATH = (
    Path(__file__).resolve().parents[1] / "scenarios" / "schema" / "scenario-v1.schema.json"
)
"""Where the generated JSON Schema is committed."""

LINK_KEYS: tuple[str, ...] = ("master/out", "slave/out", "slave/camera/left", "slave/camera/right")
"""The keys that travel through the link (DESIGN.md §2); ``network.rates_hz`` keys."""

FIXED_PATHS: tuple[str, ...] = (
    "schema",
    "name",
    "seed",
    "mode",
    "step_ms",
    "lookahead",
    "realtime",
    "duration_s",
    "coupling",
    "launch",
    "events",
    "master.device",
    "slave.robot",
)
"""Scenario paths that are fixed for a run: an event may not set them (nor anything in them)."""

_NAME_PATTERN = r"^[a-z0-9][a-z0-9._-]*$"
_TOLERANCE_MS = 1e-9  # float slack for the millisecond bounds (20.6 - 3*0.2 is 19.999...)
_SKIP_EVENT_CHECK = "telewalk_skip_event_check"


# --------------------------------------------------------------------------------------------
# errors


class ScenarioError(Exception):
    """A scenario that cannot be run: one readable line per problem.

    Attributes:
        problems: every problem found, each naming the field path, the value given and
            what was expected.
        source: the file (or ``"<string>"``) the scenario came from, when known.
    """

    def __init__(self, problems: Sequence[str], source: str | None = None) -> None:
        self.problems: list[str] = list(problems) or ["invalid scenario"]
        self.source = source
        super().__init__("\n".join(self.problems))

    def __str__(self) -> str:
        return "\n".join(self.problems)


def _problem(message: str) -> PydanticCustomError:
    """A validation error of ours: the message already names the values."""
    return PydanticCustomError("scenario", "{detail}", {"detail": message})


def _raise_problems(title: str, problems: list[tuple[tuple[str | int, ...], str, Any]]) -> None:
    """Raise every (relative loc, message, value) at once, as one ValidationError."""
    if problems:
        raise ValidationError.from_exception_data(
            title,
            [
                InitErrorDetails(type=_problem(msg), loc=loc, input=value)
                for loc, msg, value in problems
            ],
        )


def _fmt(value: Any) -> str:
    return f"{value:g}" if isinstance(value, int | float) else str(value)


# --------------------------------------------------------------------------------------------
# the model


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class Launch(_Model):
    """How each site is started: ``local`` (the orchestrator starts it on this machine) or
    ``attach`` (it already runs elsewhere and is found by its liveliness token)."""

    master: Literal["local", "attach"] = Field(
        "local", description="How the master site is started."
    )
    slave: Literal["local", "attach"] = Field("local", description="How the slave site is started.")
    network: Literal["local", "attach"] = Field(
        "local", description="How the network site is started."
    )


class Realtime(_Model):
    """What realtime mode asks of the sites' clocks (DESIGN.md §2)."""

    max_late_ms: float = Field(
        20.0,
        gt=0,
        description="A site whose control tick starts later than this behind the wall clock "
        "logs a warning (and fails the run when hard is true), ms.",
    )
    hard: bool = Field(
        False,
        description="Hard real time: a site more than max_late_ms behind the wall clock fails "
        "the run (exit 1), naming the site.",
    )


class LinkDirection(_Model):
    """One direction of the emulated link."""

    delay_ms: float = Field(140.0, ge=0, description="Mean one-way delay, ms.")
    jitter_ms: float = Field(
        2.0,
        ge=0,
        description="Standard deviation of the delay, ms; a normal truncated at ±3σ, so "
        "delay_ms - 3*jitter_ms must not be negative.",
    )
    loss: float = Field(
        0.005, ge=0, lt=1, description="Long-run probability that a message is lost."
    )
    burst_length: float = Field(
        1.0, ge=1, description="Mean length of a loss burst, messages (1 = independent losses)."
    )

    @model_validator(mode="after")
    def _delay_covers_jitter(self) -> LinkDirection:
        smallest = self.delay_ms - 3 * self.jitter_ms
        if smallest < -_TOLERANCE_MS:
            raise _problem(
                f"delay_ms={_fmt(self.delay_ms)} and jitter_ms={_fmt(self.jitter_ms)} give a "
                f"smallest one-way delay of {_fmt(smallest)} ms: delay_ms - 3*jitter_ms must be "
                f">= 0 (the jitter is a normal truncated at ±3σ); use jitter_ms <= "
                f"{_fmt(self.delay_ms / 3)} or delay_ms >= {_fmt(3 * self.jitter_ms)}"
            )
        return self


class Network(_Model):
    """The intercontinental link between the two sites (paper Sec. V-A)."""

    rate_hz: float = Field(50.0, gt=0, description="Default sample rate of every link key, Hz.")
    master_to_slave: LinkDirection = Field(
        default_factory=LinkDirection, description="The direction master → slave (forces)."
    )
    slave_to_master: LinkDirection = Field(
        default_factory=LinkDirection,
        description="The direction slave → master (poses, camera frames).",
    )
    rates_hz: dict[str, float] = Field(
        default_factory=dict,
        description="Per-key overrides of rate_hz, Hz (> 0); keys: " + ", ".join(LINK_KEYS) + ".",
    )

    @field_validator("rates_hz")
    @classmethod
    def _rates_keys_and_values(cls, rates: dict[str, float]) -> dict[str, float]:
        problems: list[tuple[tuple[str | int, ...], str, Any]] = []
        for key, rate in rates.items():
            if key not in LINK_KEYS:
                problems.append(
                    ((key,), f"unknown link key {key!r} (valid keys: {', '.join(LINK_KEYS)})", key)
                )
            elif rate <= 0:
                problems.append(((key,), f"got {rate!r}; expected a rate > 0 Hz", rate))
        _raise_problems("rates_hz", problems)
        return rates


class Admittance(_Model):
    """The master's admittance, eq. (8), per axis: ẍΔ = M⁻¹(fM − BẋΔ − KxΔ)."""

    mass_kg: float = Field(5.0, gt=0, description="Translational virtual mass M, kg.")
    damping_Ns_per_m: float = Field(50.0, ge=0, description="Translational damping B, N·s/m.")
    stiffness_N_per_m: float = Field(0.0, ge=0, description="Translational stiffness K, N/m.")
    inertia_kgm2: float = Field(0.05, gt=0, description="Rotational virtual inertia, kg·m².")
    damping_Nms_per_rad: float = Field(1.0, ge=0, description="Rotational damping, N·m·s/rad.")
    stiffness_Nm_per_rad: float = Field(0.0, ge=0, description="Rotational stiffness, N·m/rad.")

    @model_validator(mode="after")
    def _not_free(self) -> Admittance:
        # Eq. (8) with neither damping nor stiffness lets the handle drift under any force:
        # the MasterAdmittance FMU refuses it, so the scenario does too, naming the field.
        problems: list[tuple[tuple[str | int, ...], str, Any]] = []
        if self.damping_Ns_per_m == 0 and self.stiffness_N_per_m == 0:
            problems.append(
                (
                    ("damping_Ns_per_m",),
                    "damping and stiffness are both 0: the handle would drift",
                    0,
                )
            )
        if self.damping_Nms_per_rad == 0 and self.stiffness_Nm_per_rad == 0:
            problems.append(
                (
                    ("damping_Nms_per_rad",),
                    "damping and stiffness are both 0: the handle would drift",
                    0,
                )
            )
        if problems:
            _raise_problems("admittance", problems)
        return self


class PathPoint(_Model):
    """A waypoint of a person's intended path, world frame (z up). The person model moves
    between waypoints and holds the last one."""

    t: float = Field(ge=0, description="Time of the waypoint, s of simulated time.")
    x: float = Field(0.0, description="Position x, m.")
    y: float = Field(0.0, description="Position y, m.")
    yaw: float = Field(0.0, description="Heading about z, rad.")


def _check_path(points: list[PathPoint]) -> list[PathPoint]:
    problems: list[tuple[tuple[str | int, ...], str, Any]] = []
    for i in range(1, len(points)):
        if points[i].t <= points[i - 1].t:
            problems.append(
                (
                    (i, "t"),
                    f"got {points[i].t!r}; expected a time after path[{i - 1}].t = "
                    f"{points[i - 1].t!r} (waypoint times must be strictly increasing)",
                    points[i].t,
                )
            )
    _raise_problems("path", problems)
    return points


def _origin_path() -> list[PathPoint]:
    return [PathPoint(t=0.0)]


class Gripper(_Model):
    """Gripper aperture references (0 = closed, 1 = open)."""

    right: float = Field(1.0, ge=0, le=1, description="Right gripper aperture reference, 0..1.")
    left: float = Field(1.0, ge=0, le=1, description="Left gripper aperture reference, 0..1.")


class Head(_Model):
    """Head orientation reference of the operator (drives the robot's head)."""

    yaw_rad: float = Field(0.0, description="Head yaw reference, rad.")
    pitch_rad: float = Field(0.0, description="Head pitch reference, rad.")


class Operator(_Model):
    """The simulated operator at the master site: a spring–damper toward an intended path."""

    role: Literal["leader", "follower"] = Field(
        "leader", description="leader: walks the path; follower: yields to the felt force."
    )
    stiffness_N_per_m: float = Field(300.0, gt=0, description="Arm stiffness toward the path, N/m.")
    damping_Ns_per_m: float = Field(30.0, ge=0, description="Arm damping, N·s/m.")
    path: list[PathPoint] = Field(
        default_factory=_origin_path,
        min_length=1,
        description="Intended path (at least one waypoint, t strictly increasing).",
    )
    gripper: Gripper = Field(default_factory=Gripper, description="Gripper aperture references.")
    head: Head = Field(default_factory=Head, description="Head orientation references.")

    _path_increasing = field_validator("path")(_check_path)


class Device1Dof(_Model):
    """The master device of the 1-DOF example: a handle of mass mass_kg that the operator
    pushes and a PD servo pulls toward the slave position it receives (force–position)."""

    mass_kg: float = Field(2.0, gt=0, description="Handle mass, kg.")
    position_kp_N_per_m: float = Field(
        4000.0, gt=0, description="Stiffness of the servo toward the received slave position, N/m."
    )
    position_kd_Ns_per_m: float = Field(150.0, ge=0, description="Damping of that servo, N·s/m.")
    publish_hz: float = Field(
        50.0, gt=0, description="Rate at which the operator force is sent, Hz."
    )


class Master(_Model):
    """The master site: operator + haptic interface (paper Sec. IV)."""

    device: str = Field(
        "mhi",
        description="The master device: a master variant of sides.registry "
        "('mhi' = mobile haptic interface; 'mass_1dof' = the 1-DOF example).",
    )
    admittance: Admittance = Field(default_factory=Admittance, description="Eq. (8) parameters.")
    operator: Operator = Field(default_factory=Operator, description="The simulated operator.")
    mass_1dof: Device1Dof | None = Field(
        None,
        description="Parameters of the 1-DOF example device (required when device is mass_1dof).",
    )

    @field_validator("device")
    @classmethod
    def _device_available(cls, device: str) -> str:
        available = registry.variants("master")
        if device not in available:
            raise _problem(
                f"{device!r} is not available in this version (available: {', '.join(available)})"
            )
        return device

    @model_validator(mode="after")
    def _example_block(self) -> Master:
        if self.device == "mass_1dof" and self.mass_1dof is None:
            _raise_problems(
                "master",
                [(("mass_1dof",), "required when master.device is 'mass_1dof' (got none)", None)],
            )
        if self.device != "mass_1dof" and self.mass_1dof is not None:
            _raise_problems(
                "master",
                [
                    (
                        ("mass_1dof",),
                        f"only used when master.device is 'mass_1dof' (device is {self.device!r})",
                        None,
                    )
                ],
            )
        return self


class HandAdmittance(_Model):
    """The robot's hand admittance, eq. (4): Λ r̈ + B ṙ = f (the mass is the operational-space
    inertia Λ)."""

    damping_Ns_per_m: float = Field(60.0, ge=0, description="Translational damping B, N·s/m.")
    damping_Nms_per_rad: float = Field(2.0, ge=0, description="Rotational damping B, N·m·s/rad.")


class Cameras(_Model):
    """The robot's head cameras (JPEG frames for the operator's display)."""

    rate_hz: float = Field(5.0, ge=0, description="Frame rate, Hz (0 turns the cameras off).")
    width: int = Field(320, gt=0, description="Image width, pixels.")
    height: int = Field(240, gt=0, description="Image height, pixels.")


class Collaborator(_Model):
    """The simulated on-site collaborator holding the robot's hands."""

    role: Literal["leader", "follower"] = Field(
        "follower", description="leader: walks the path; follower: yields to the felt force."
    )
    stiffness_N_per_m: float = Field(100.0, gt=0, description="Arm stiffness toward the path, N/m.")
    damping_Ns_per_m: float = Field(20.0, ge=0, description="Arm damping, N·s/m.")
    path: list[PathPoint] = Field(
        default_factory=_origin_path,
        min_length=1,
        description="Intended path (at least one waypoint, t strictly increasing).",
    )

    _path_increasing = field_validator("path")(_check_path)


class Environment1Dof(_Model):
    """What the 1-DOF example slave touches."""

    kind: Literal["wall", "spring"] = Field(
        "wall",
        description="wall: a spring–damper that only pushes back beyond position_m; "
        "spring: a spring–damper anchored at position_m, both ways.",
    )
    position_m: float = Field(0.10, description="Wall surface / spring anchor position, m.")
    stiffness_N_per_m: float = Field(2000.0, ge=0, description="Contact stiffness, N/m.")
    damping_Ns_per_m: float = Field(10.0, ge=0, description="Contact damping, N·s/m.")


class Slave1Dof(_Model):
    """The slave of the 1-DOF example: a virtual mass under admittance, eq. (4), M r̈ + B ṙ = f,
    driven by the received operator force and the environment; it returns its position."""

    mass_kg: float = Field(2.0, gt=0, description="Virtual mass M of eq. (4), kg.")
    damping_Ns_per_m: float = Field(
        40.0, gt=0, description="Damping B of eq. (4), N·s/m (> 0: eq. (4) has no stiffness)."
    )
    publish_hz: float = Field(50.0, gt=0, description="Rate at which the position is sent, Hz.")
    environment: Environment1Dof = Field(
        default_factory=Environment1Dof, description="The environment the mass touches."
    )


class Slave(_Model):
    """The slave site: the robot, its controllers and the collaborator (paper Sec. III)."""

    robot: str = Field(
        "hrp2",
        description="The robot: a slave variant of sides.registry "
        "('hrp2' = HRP-2-class humanoid; 'mass_1dof' = the 1-DOF example).",
    )
    pattern_generator: Literal["preview", "mpc"] = Field(
        "preview", description="Walking pattern generator: Kajita preview control or online MPC."
    )
    walking: bool = Field(
        False,
        description="Whether the robot steps when its hands are pulled out of their workspace "
        "(the step decision of Sec. III-D); false: it stands.",
    )
    hand_admittance: HandAdmittance = Field(
        default_factory=HandAdmittance, description="Eq. (4) damping."
    )
    cameras: Cameras = Field(default_factory=Cameras, description="Head cameras.")
    collaborator: Collaborator = Field(
        default_factory=Collaborator, description="The simulated on-site collaborator."
    )
    mass_1dof: Slave1Dof | None = Field(
        None,
        description="Parameters of the 1-DOF example slave (required when robot is mass_1dof).",
    )

    @field_validator("robot")
    @classmethod
    def _robot_available(cls, robot: str) -> str:
        available = registry.variants("slave")
        if robot not in available:
            raise _problem(
                f"{robot!r} is not available in this version (available: {', '.join(available)})"
            )
        return robot

    @model_validator(mode="after")
    def _example_block(self) -> Slave:
        if self.robot == "mass_1dof" and self.mass_1dof is None:
            _raise_problems(
                "slave",
                [(("mass_1dof",), "required when slave.robot is 'mass_1dof' (got none)", None)],
            )
        if self.robot != "mass_1dof" and self.mass_1dof is not None:
            _raise_problems(
                "slave",
                [
                    (
                        ("mass_1dof",),
                        f"only used when slave.robot is 'mass_1dof' (robot is {self.robot!r})",
                        None,
                    )
                ],
            )
        return self


class Event(_Model):
    """A time-triggered change of run-time parameters."""

    t: float = Field(ge=0, description="When the event fires, s of simulated time (<= duration_s).")
    set: dict[str, Any] = Field(
        min_length=1,
        description="Dotted scenario paths and their new values, e.g. "
        "{'network.master_to_slave.loss': 0.05}; a dict key is the last part "
        "('network.rates_hz.slave/camera/left').",
    )

    @property
    def t_ns(self) -> int:
        """The event time in integer nanoseconds."""
        return round(self.t * 1e9)


class Scenario(_Model):
    """A telewalk scenario, format version 1 (DESIGN.md §3)."""

    schema_id: Literal["telewalk/scenario/v1"] = Field(
        alias="schema", description="Format and version of this file: telewalk/scenario/v1."
    )
    name: str = Field(
        pattern=_NAME_PATTERN,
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
    #: d_min of the whole run, carried from the scenario as loaded into every state its
    #: events make (a later state alone no longer knows the delays before its events).
    _run_smallest_delay_ms: float | None = PrivateAttr(default=None)

    @field_validator("step_ms", mode="before")
    @classmethod
    def _whole_milliseconds(cls, value: Any) -> Any:
        if isinstance(value, float) and math.isfinite(value):
            if value.is_integer():
                return int(value)
            raise _problem(
                f"got {value!r}; expected a whole number of milliseconds "
                "(the sites' physics runs at 1 ms)"
            )
        return value

    @field_validator("coupling")
    @classmethod
    def _coupling_available(cls, coupling: str) -> str:
        if coupling != "end_effector":
            raise _problem(
                f"coupling {coupling!r} is not available in this version (available: end_effector)"
            )
        return coupling

    @field_validator("events")
    @classmethod
    def _event_paths(cls, events: list[Event]) -> list[Event]:
        # What can be checked without the rest of the scenario, so that it is reported even
        # when other fields are wrong; the values are checked by _whole_scenario.
        problems: list[tuple[tuple[str | int, ...], str, Any]] = []
        for i, event in enumerate(events):
            for path, value in event.set.items():
                why = _fixed_path(path) or _resolve(None, path)[1]
                if why:
                    problems.append(((i, "set", path), why, value))
        _raise_problems("events", problems)
        return events

    @model_validator(mode="after")
    def _whole_scenario(self, info: ValidationInfo) -> Scenario:
        problems: list[tuple[tuple[str | int, ...], str, Any]] = []
        if self.mode == "lockstep":
            for direction in ("master_to_slave", "slave_to_master"):
                link: LinkDirection = getattr(self.network, direction)
                smallest = link.delay_ms - 3 * link.jitter_ms
                if smallest < self.step_ms - _TOLERANCE_MS:
                    problems.append(
                        (
                            ("network", direction),
                            f"delay_ms={_fmt(link.delay_ms)} and jitter_ms={_fmt(link.jitter_ms)} "
                            f"give a smallest one-way delay (delay_ms - 3*jitter_ms) of "
                            f"{_fmt(smallest)} ms, less than step_ms={self.step_ms}: in lockstep "
                            "mode it must be at least step_ms, so every message is delivered in "
                            "the step that contains its due time; the smallest allowed delay_ms "
                            f"is {_fmt(self.step_ms + 3 * link.jitter_ms)} "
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
        skip = bool(info.context and info.context.get(_SKIP_EVENT_CHECK))
        if self.events and not skip:
            # Apply the events in time order (file order for equal times) to a copy without
            # events and re-validate after each, so a value is checked in the state it lands in.
            state = self.model_dump(by_alias=True)
            state["events"] = []
            order = sorted(range(len(self.events)), key=lambda j: self.events[j].t)
            base_ok = not problems
            for i in order:
                new_state, errors = _apply_changes(state, self.events[i].set, revalidate=base_ok)
                for rel_loc, message, value in errors:
                    problems.append((("events", i, "set", *rel_loc), message, value))
                if not errors:
                    state = new_state
        _raise_problems("Scenario", problems)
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
        return max(1, math.floor((self.smallest_delay_ms + _TOLERANCE_MS) / self.step_ms))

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
            raise ScenarioError([f"set: got {_show(changes)}; expected a non-empty mapping"])
        changed = self._with_changes(changes)
        changed._run_smallest_delay_ms = self.smallest_delay_ms  # the whole run's, as loaded
        return changed

    def _with_changes(self, changes: dict[str, Any]) -> Scenario:
        """:meth:`apply_set` without carrying the run's d_min (which is computed from it)."""
        state, errors = _apply_changes(self.to_data(), changes, revalidate=True)
        if errors:
            raise ScenarioError([f"{loc[0] if loc else 'set'}: {msg}" for loc, msg, _ in errors])
        # The events were checked against the scenario as loaded; do not re-check them here.
        return Scenario.model_validate(state, context={_SKIP_EVENT_CHECK: True})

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
        return _validate(state)


# --------------------------------------------------------------------------------------------
# dotted paths (events, apply_set)


def _field_types(model: type[BaseModel]) -> dict[str, Any]:
    """The fields of a model by the name used in files (the alias, if any) → annotation."""
    return {(info.alias or name): info.annotation for name, info in model.model_fields.items()}


def _unwrap(annotation: Any) -> Any:
    """``X | None`` → X (the non-None member)."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(annotation) if a is not type(None)]
        if len(members) == 1:
            return members[0]
    return annotation


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def _type_at(loc: Sequence[str | int]) -> Any:
    """The annotation at ``loc`` inside a Scenario (None when the loc leaves the model)."""
    current: Any = Scenario
    for part in loc:
        current = _unwrap(current)
        origin = typing.get_origin(current)
        if _is_model(current) and isinstance(part, str):
            current = _field_types(current).get(part)
            if current is None:
                return None
        elif origin is list and isinstance(part, int):
            current = typing.get_args(current)[0]
        elif origin is dict:
            current = typing.get_args(current)[1]
        else:
            return None
    return _unwrap(current)


def _fixed_path(path: str) -> str | None:
    """Why ``path`` may not be set by an event, or None."""
    for fixed in FIXED_PATHS:
        if path == fixed:
            return f"{path} cannot be changed by an event (it is fixed for the whole run)"
        if path.startswith(fixed + "."):
            return f"{path} cannot be changed by an event ({fixed} is fixed for the whole run)"
        if fixed.startswith(path + "."):
            return (
                f"{path} cannot be changed by an event: it holds {fixed}, which is fixed for "
                "the whole run (set the fields inside it instead)"
            )
    return None


def _resolve(state: dict[str, Any] | None, path: str) -> tuple[tuple[str | int, ...] | None, str]:
    """The loc that dotted ``path`` names, or (None, why not).

    With ``state`` (a Scenario dump) the path must also exist in it (no step through a null
    block, list indices in range); with None only the structure of the format is checked.
    A dict field takes the rest of the path as its key (``network.rates_hz.slave/out``).
    """
    parts = path.split(".")
    if not path or any(not p for p in parts):
        return None, "not a dotted path to a scenario field (e.g. network.master_to_slave.loss)"
    current: Any = Scenario
    data: Any = state
    loc: list[str | int] = []
    for i, part in enumerate(parts):
        where = _render_path(tuple(loc)) or "the scenario"
        current = _unwrap(current)
        origin = typing.get_origin(current)
        if _is_model(current):
            fields = _field_types(current)
            if part not in fields:
                return None, (
                    f"no such field: {where} has no field {part!r}"
                    f"{_suggest(part, list(fields))} (fields: {', '.join(fields)})"
                )
            loc.append(part)
            current = fields[part]
            if state is not None:
                data = data.get(part) if isinstance(data, dict) else None
                if data is None and i + 1 < len(parts):
                    return None, f"no such field: {_render_path(tuple(loc))} is not set (null)"
        elif origin is dict:
            loc.append(".".join(parts[i:]))
            return tuple(loc), ""
        elif origin is list:
            in_range = part.isdigit() and (
                state is None or (isinstance(data, list) and int(part) < len(data))
            )
            if not in_range:
                size = f" of {len(data)} item(s)" if isinstance(data, list) else ""
                return None, f"no such field: {where} is a list{size}, {part!r} is not an index"
            loc.append(int(part))
            current = typing.get_args(current)[0]
            if state is not None:
                data = data[int(part)]
        else:
            return None, f"no such field: {where} is a value, it has no field {part!r}"
    return tuple(loc), ""


def _put(state: dict[str, Any], loc: tuple[str | int, ...], value: Any) -> None:
    target: Any = state
    for part in loc[:-1]:
        target = target[part]
    target[loc[-1]] = copy.deepcopy(value)


def _apply_changes(
    state: dict[str, Any], changes: dict[str, Any], *, revalidate: bool
) -> tuple[dict[str, Any], list[tuple[tuple[str | int, ...], str, Any]]]:
    """Apply dotted-path ``changes`` to a copy of ``state``.

    Returns the new state and the problems, each as (loc relative to the changes: the path
    string as one key, message, value). With ``revalidate`` the new state is validated as a
    whole scenario (without its events).
    """
    new_state = copy.deepcopy(state)
    errors: list[tuple[tuple[str | int, ...], str, Any]] = []
    applied: dict[str, Any] = {}
    for path, value in changes.items():
        if not isinstance(path, str):
            errors.append(((str(path),), f"got {_show(path)}; expected a dotted path string", path))
            continue
        why = _fixed_path(path)
        if why:
            errors.append(((path,), why, value))
            continue
        loc, why = _resolve(new_state, path)
        if loc is None:
            errors.append(((path,), why, value))
            continue
        _put(new_state, loc, value)
        applied[path] = value
    if not revalidate or not applied:
        return new_state, errors
    try:
        Scenario.model_validate(dict(new_state, events=[]))
    except ValidationError as exc:
        errors.extend(_changes_errors(exc, applied))
    return new_state, errors


def _changes_errors(
    exc: ValidationError, changes: dict[str, Any]
) -> list[tuple[tuple[str | int, ...], str, Any]]:
    """Attribute the errors of a re-validated scenario to the changed paths."""
    locs: dict[str, tuple[str | int, ...]] = {}
    for path in changes:
        loc, _ = _resolve(None, path)
        locs[path] = loc or (path,)
    out: list[tuple[tuple[str | int, ...], str, Any]] = []
    for error in exc.errors(include_url=False):
        inner_loc = tuple(error["loc"])
        message = _message(error)
        owner = next(
            (p for p, loc in locs.items() if inner_loc[: len(loc)] == loc),
            None,
        )
        if owner is not None:
            rest = inner_loc[len(locs[owner]) :]
            text = f"{_render_path(rest).lstrip('.')}: {message}" if rest else message
            out.append(((owner,), text, changes[owner]))
        else:
            where = _render_path(inner_loc) or "the scenario"
            target = (next(iter(changes)),) if len(changes) == 1 else ()
            shown = ", ".join(f"{p}={_show(v)}" for p, v in changes.items())
            out.append((target, f"setting {shown} breaks {where}: {message}", None))
    return out


# --------------------------------------------------------------------------------------------
# translating pydantic errors into readable problems


def _render_path(loc: Sequence[str | int]) -> str:
    """('events', 0, 'set', 'a.b') → "events[0].set['a.b']"."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif "." in part or not part:
            out += f"[{part!r}]"
        else:
            out += f".{part}" if out else part
    return out


def _render(loc: Sequence[str | int], message: str, line: int | None = None) -> str:
    where = _render_path(loc) or "scenario"
    suffix = f" (line {line})" if line is not None else ""
    return f"{where}: {message}{suffix}"


def _show(value: Any, limit: int = 60) -> str:
    text = "none" if value is None else repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _suggest(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


_EXPECTED: dict[str, Callable[[dict[str, Any]], str]] = {
    "greater_than": lambda c: f"a number > {_fmt(c['gt'])}",
    "greater_than_equal": lambda c: f"a number >= {_fmt(c['ge'])}",
    "less_than": lambda c: f"a number < {_fmt(c['lt'])}",
    "less_than_equal": lambda c: f"a number <= {_fmt(c['le'])}",
    "finite_number": lambda c: "a finite number",
    "float_type": lambda c: "a number",
    "float_parsing": lambda c: "a number",
    "int_type": lambda c: "an integer",
    "int_parsing": lambda c: "an integer",
    "int_from_float": lambda c: "an integer",
    "string_type": lambda c: "a string",
    "bool_type": lambda c: "true or false",
    "dict_type": lambda c: "a mapping",
    "model_type": lambda c: "a mapping",
    "model_attributes_type": lambda c: "a mapping",
    "list_type": lambda c: "a list",
    "literal_error": lambda c: str(c["expected"]),
    "string_pattern_mismatch": lambda c: f"a string matching {c['pattern']}",
    "too_short": lambda c: f"at least {c['min_length']} item(s)",
    "too_long": lambda c: f"at most {c['max_length']} item(s)",
}


def _message(error: Any) -> str:
    """One pydantic error (without its location) as 'got …; expected …'."""
    kind = error["type"]
    ctx = error.get("ctx") or {}
    loc = tuple(error["loc"])
    if kind == "scenario":
        return str(ctx.get("detail", error["msg"]))
    if kind == "missing":
        return "required field is missing"
    if kind == "extra_forbidden":
        parent = _type_at(loc[:-1])
        if _is_model(parent):
            fields = list(_field_types(parent))
            name = str(loc[-1])
            return f"unknown field{_suggest(name, fields)} (valid fields: {', '.join(fields)})"
        return "unknown field"
    if kind in _EXPECTED:
        expected = _EXPECTED[kind](ctx)
    else:
        msg = str(error["msg"])
        expected = msg.removeprefix("Input should be ").removeprefix("Value error, ")
    return f"got {_show(error.get('input'))}; expected {expected}"


def _translate(
    exc: ValidationError, line_of: Callable[[tuple[str | int, ...]], int | None] | None = None
) -> list[str]:
    problems = []
    for error in exc.errors(include_url=False):
        loc = tuple(error["loc"])
        problems.append(_render(loc, _message(error), line_of(loc) if line_of else None))
    return problems


def _validate(
    data: Any,
    source: str | None = None,
    line_of: Callable[[tuple[str | int, ...]], int | None] | None = None,
) -> Scenario:
    if not isinstance(data, dict):
        kind = "nothing (an empty document)" if data is None else f"a {type(data).__name__}"
        raise ScenarioError(
            [f"top level: expected a mapping of scenario fields (schema, name, …), got {kind}"],
            source,
        )
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_translate(exc, line_of), source) from None


# --------------------------------------------------------------------------------------------
# YAML


class _Loader(yaml.SafeLoader):
    """Safe YAML that refuses duplicate keys and reads ``1e3`` as a number (as YAML 1.2)."""

    def construct_mapping(self, node: yaml.Node, deep: bool = False) -> dict[Any, Any]:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, yaml.Node] = {}
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue
                if first is not None:
                    raise yaml.constructor.ConstructorError(
                        "while constructing a mapping",
                        node.start_mark,
                        f"found duplicate key {key!r} (first at line {first.start_mark.line + 1})",
                        key_node.start_mark,
                    )
                seen[key] = key_node
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _node_line(root: yaml.Node | None, loc: tuple[str | int, ...]) -> int | None:
    """The 1-based line of the YAML node at ``loc`` (or of the deepest node on the way)."""
    if root is None:
        return None
    node = root
    line = node.start_mark.line
    for part in loc:
        found: yaml.Node | None = None
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                if isinstance(key_node, yaml.ScalarNode) and key_node.value == str(part):
                    found, line = value_node, key_node.start_mark.line
                    break
        elif (
            isinstance(node, yaml.SequenceNode)
            and isinstance(part, int)
            and 0 <= part < len(node.value)
        ):
            found = node.value[part]
            line = found.start_mark.line
        if found is None:
            break
        node = found
    return line + 1


def parse_scenario(text: str, source: str = "<string>") -> Scenario:
    """Parse and validate a scenario from YAML ``text``.

    Raises:
        ScenarioError: a YAML syntax error (with line and column), a top level that is not a
            mapping, or every schema problem (each with its line).
    """
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
        data = loader.construct_document(root) if root is not None else None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark is not None else source
        problem = getattr(exc, "problem", None) or str(exc)
        context = getattr(exc, "context", None)
        context_mark = getattr(exc, "context_mark", None)
        if context and context_mark is not None and context_mark is not mark:
            context += f" (from line {context_mark.line + 1}, column {context_mark.column + 1})"
        detail = f"{context}: {problem}" if context else str(problem)
        raise ScenarioError([f"{where}: YAML syntax error: {detail}"], source) from None
    finally:
        loader.dispose()
    scenario = _validate(data, source, lambda loc: _node_line(root, loc))
    scenario._source_text = text
    return scenario


def load_scenario_text(path: str | Path) -> tuple[Scenario, str]:
    """Load a scenario file and also return its text (the recorder stores it in the MCAP).

    Raises:
        ScenarioError: a missing or unreadable file, or an invalid scenario.
    """
    path = Path(path)
    source = str(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ScenarioError([f"{source}: no such scenario file"], source) from None
    except IsADirectoryError:
        raise ScenarioError([f"{source}: is a directory, not a scenario file"], source) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            [f"{source}: not UTF-8 text (byte {exc.start}: {exc.reason})"], source
        ) from None
    except OSError as exc:
        raise ScenarioError([f"{source}: cannot read: {exc.strerror or exc}"], source) from None
    return parse_scenario(text, source), text


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario file (its text stays in ``Scenario.source_text``).

    Raises:
        ScenarioError: a missing or unreadable file, a YAML syntax error, a top level that is
            not a mapping, or every schema problem.
    """
    return load_scenario_text(path)[0]


# --------------------------------------------------------------------------------------------
# JSON Schema and command line


def scenario_json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of scenario format v1.

    It carries the structure, types and ranges; the checks across fields (the lockstep
    bound, events, available devices and robots) are made by :func:`load_scenario`.
    """
    schema = Scenario.model_json_schema(by_alias=True)
    schema.pop("title", None)
    description = schema.pop("description", "")
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_URI,
        "title": "telewalk scenario v1",
        "description": description
        + " Checks across fields (the lockstep delay bound, events, available devices and "
        "robots) are made by `python -m orchestrator.scenario FILE`.",
        **schema,
    }


def scenario_json_schema_text() -> str:
    """The JSON Schema as the text committed in ``scenarios/schema/``."""
    return json.dumps(scenario_json_schema(), indent=2, ensure_ascii=False) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m orchestrator.scenario [--write-schema [PATH]] [FILE ...]``.

    Returns 0 when all went well, 2 when a scenario file is invalid.
    """
    parser = argparse.ArgumentParser(
        prog="python -m orchestrator.scenario", description="Scenario format v1: validate, schema."
    )
    parser.add_argument(
        "--write-schema",
        nargs="?",
        const=str(SCHEMA_PATH),
        metavar="PATH",
        help=f"write the JSON Schema (default {SCHEMA_PATH})",
    )
    parser.add_argument("files", nargs="*", help="scenario files to validate")
    args = parser.parse_args(argv)
    if args.write_schema is None and not args.files:
        parser.print_usage(sys.stderr)
        return 2
    if args.write_schema is not None:
        out = Path(args.write_schema)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(scenario_json_schema_text(), encoding="utf-8")
        print(f"wrote {out}")
    status = 0
    for file in args.files:
        try:
            scenario = load_scenario(file)
        except ScenarioError as exc:
            print(f"{file}: invalid scenario", file=sys.stderr)
            for problem in exc.problems:
                print(f"  {problem}", file=sys.stderr)
            status = 2
        else:
            print(
                f"{file}: ok ({scenario.name}, {scenario.n_steps} steps of {scenario.step_ms} ms)"
            )
    return status


if __name__ == "__main__":
    sys.exit(main())
