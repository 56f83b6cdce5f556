"""The sections of a scenario: the link, the two sites, the simulated people and the events.

Each is a strict, frozen pydantic model whose fields carry their unit in their name and a
description that goes into the JSON Schema; the checks inside one section (the jitter
against the delay, an admittance that would drift, waypoint times, the variant of a site
and its example block) live with it. The whole scenario and the checks across sections
are :class:`sides.scenario.model.Scenario`.

``master.device`` and ``slave.robot`` are checked against the variants of the validation
context (:mod:`sides.scenario.context`), not against a list of the schema's own.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator, model_validator

from sides.scenario.context import check_variant
from sides.scenario.errors import Problem, fmt, problem, raise_problems

__all__ = [
    "LINK_KEYS",
    "TOLERANCE_MS",
    "Admittance",
    "Block",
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
    "Realtime",
    "Slave",
    "Slave1Dof",
]

LINK_KEYS: tuple[str, ...] = ("master/out", "slave/out", "slave/camera/left", "slave/camera/right")
"""The keys that travel through the link (DESIGN.md §2); ``network.rates_hz`` keys."""

TOLERANCE_MS = 1e-9
"""Float slack for the millisecond bounds (20.6 - 3*0.2 is 19.999...)."""


class Block(BaseModel):
    """A part of a scenario: unknown fields refused, no type coercion, finite numbers, frozen."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


class Launch(Block):
    """How each site is started: ``local`` (the orchestrator starts it on this machine) or
    ``attach`` (it already runs elsewhere and is found by its liveliness token)."""

    master: Literal["local", "attach"] = Field(
        "local", description="How the master site is started."
    )
    slave: Literal["local", "attach"] = Field("local", description="How the slave site is started.")
    network: Literal["local", "attach"] = Field(
        "local", description="How the network site is started."
    )


class Realtime(Block):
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


class LinkDirection(Block):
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
        if smallest < -TOLERANCE_MS:
            raise problem(
                f"delay_ms={fmt(self.delay_ms)} and jitter_ms={fmt(self.jitter_ms)} give a "
                f"smallest one-way delay of {fmt(smallest)} ms: delay_ms - 3*jitter_ms must be "
                f">= 0 (the jitter is a normal truncated at ±3σ); use jitter_ms <= "
                f"{fmt(self.delay_ms / 3)} or delay_ms >= {fmt(3 * self.jitter_ms)}"
            )
        return self


class Network(Block):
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
        problems: list[Problem] = []
        for key, rate in rates.items():
            if key not in LINK_KEYS:
                problems.append(
                    ((key,), f"unknown link key {key!r} (valid keys: {', '.join(LINK_KEYS)})", key)
                )
            elif rate <= 0:
                problems.append(((key,), f"got {rate!r}; expected a rate > 0 Hz", rate))
        raise_problems("rates_hz", problems)
        return rates


class Admittance(Block):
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
        problems: list[Problem] = []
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
            raise_problems("admittance", problems)
        return self


class PathPoint(Block):
    """A waypoint of a person's intended path, world frame (z up). The person model moves
    between waypoints and holds the last one."""

    t: float = Field(ge=0, description="Time of the waypoint, s of simulated time.")
    x: float = Field(0.0, description="Position x, m.")
    y: float = Field(0.0, description="Position y, m.")
    yaw: float = Field(0.0, description="Heading about z, rad.")


def _check_path(points: list[PathPoint]) -> list[PathPoint]:
    problems: list[Problem] = []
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
    raise_problems("path", problems)
    return points


def _origin_path() -> list[PathPoint]:
    return [PathPoint(t=0.0)]


class Gripper(Block):
    """Gripper aperture references (0 = closed, 1 = open)."""

    right: float = Field(1.0, ge=0, le=1, description="Right gripper aperture reference, 0..1.")
    left: float = Field(1.0, ge=0, le=1, description="Left gripper aperture reference, 0..1.")


class Head(Block):
    """Head orientation reference of the operator (drives the robot's head)."""

    yaw_rad: float = Field(0.0, description="Head yaw reference, rad.")
    pitch_rad: float = Field(0.0, description="Head pitch reference, rad.")


class Operator(Block):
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


class Device1Dof(Block):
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


class Master(Block):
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
    def _device_available(cls, device: str, info: ValidationInfo) -> str:
        check_variant("master", device, info.context)
        return device

    @model_validator(mode="after")
    def _example_block(self) -> Master:
        if self.device == "mass_1dof" and self.mass_1dof is None:
            raise_problems(
                "master",
                [(("mass_1dof",), "required when master.device is 'mass_1dof' (got none)", None)],
            )
        if self.device != "mass_1dof" and self.mass_1dof is not None:
            raise_problems(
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


class HandAdmittance(Block):
    """The robot's hand admittance, eq. (4): Λ r̈ + B ṙ = f (the mass is the operational-space
    inertia Λ)."""

    damping_Ns_per_m: float = Field(60.0, ge=0, description="Translational damping B, N·s/m.")
    damping_Nms_per_rad: float = Field(2.0, ge=0, description="Rotational damping B, N·m·s/rad.")


class Cameras(Block):
    """The robot's head cameras (JPEG frames for the operator's display)."""

    rate_hz: float = Field(5.0, ge=0, description="Frame rate, Hz (0 turns the cameras off).")
    width: int = Field(320, gt=0, description="Image width, pixels.")
    height: int = Field(240, gt=0, description="Image height, pixels.")


class Collaborator(Block):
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


class Environment1Dof(Block):
    """What the 1-DOF example slave touches."""

    kind: Literal["wall", "spring"] = Field(
        "wall",
        description="wall: a spring–damper that only pushes back beyond position_m; "
        "spring: a spring–damper anchored at position_m, both ways.",
    )
    position_m: float = Field(0.10, description="Wall surface / spring anchor position, m.")
    stiffness_N_per_m: float = Field(2000.0, ge=0, description="Contact stiffness, N/m.")
    damping_Ns_per_m: float = Field(10.0, ge=0, description="Contact damping, N·s/m.")


class Slave1Dof(Block):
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


class Slave(Block):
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
        True,
        description="Whether the robot steps when its hands are pulled out of their workspace "
        "(the step decision of Sec. III-D), with slave.pattern_generator; false: it stands "
        "(a scenario meant to stand says so). The default was false before: a robot pulled by "
        "its hands then never stepped, and fell.",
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
    def _robot_available(cls, robot: str, info: ValidationInfo) -> str:
        check_variant("slave", robot, info.context)
        return robot

    @model_validator(mode="after")
    def _example_block(self) -> Slave:
        if self.robot == "mass_1dof" and self.mass_1dof is None:
            raise_problems(
                "slave",
                [(("mass_1dof",), "required when slave.robot is 'mass_1dof' (got none)", None)],
            )
        if self.robot != "mass_1dof" and self.mass_1dof is not None:
            raise_problems(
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


class Event(Block):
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
