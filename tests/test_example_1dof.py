"""Tests of the 1-DOF bilateral example (sides/examples/bilateral_1dof.py): the two devices
driven directly and connected by an ideal loopback inside the test."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from types import SimpleNamespace
from typing import Any

import pytest

from sides.bus import keys
from sides.bus.messages import ArmReference, MasterOut, Message, SlaveOut, Telemetry
from sides.examples.bilateral_1dof import MasterMass1Dof, PathTarget, SlaveMass1Dof
from sides.runtime import Inbound
from sides.scenario import Scenario, parse_scenario
from sides.units import NS_PER_S

from .conftest import EXAMPLE, example_scenario, site_context

MS = 1_000_000


def make_scenario(changes: dict[str, Any] | None = None) -> Scenario:
    """The 1-DOF example without its events, the operator pushing to 0.25 m and holding."""
    path = [{"t": 0, "x": 0.0}, {"t": 3, "x": 0.25}]
    return example_scenario(
        {"master.operator.path": path, **(changes or {})}, events=[], duration_s=60
    )


context = site_context


class Loopback:
    """Master and slave connected by an ideal link: each message published on master/out or
    slave/out is due at the other site one step after it was sampled (t_ns + h) and handed
    over in the step that contains that time. ``drop`` may refuse a message."""

    def __init__(
        self, scenario: Scenario, drop: Callable[[str, Message], bool] = lambda _k, _m: False
    ) -> None:
        self.master = MasterMass1Dof(context("master", scenario))
        self.slave = SlaveMass1Dof(context("slave", scenario))
        self.h = scenario.step_ns
        self.k = 0
        self.drop = drop
        self.queue: dict[str, dict[int, list[Inbound]]] = {
            "master": defaultdict(list),
            "slave": defaultdict(list),
        }
        self.published: dict[str, list[Message]] = defaultdict(list)
        self.delivered: dict[str, list[Inbound]] = defaultdict(list)

    def run(self, seconds: float) -> None:
        for _ in range(round(seconds * NS_PER_S / self.h)):
            k, h = self.k, self.h
            t = k * h
            for site in (self.master, self.slave):
                inbox = sorted(self.queue[site.role].pop(k, []), key=lambda m: m.due_ns)
                for item in inbox:
                    assert t <= item.due_ns < t + h
                self.delivered[site.role].extend(inbox)
                site.step(t, h, inbox)
            for site, other in ((self.master, "slave"), (self.slave, "master")):
                for suffix, msg in site.ctx.outbox.take():
                    self.published[suffix].append(msg)
                    if suffix in (keys.MASTER_OUT, keys.SLAVE_OUT) and not self.drop(suffix, msg):
                        due = msg.t_ns + h
                        assert due // h > k
                        self.queue[other][due // h].append(Inbound(suffix, due, msg, msg.encode()))
            self.k += 1

    def telemetry(self, role: str) -> list[Telemetry]:
        out = self.published[keys.telemetry(role)]
        assert all(isinstance(m, Telemetry) for m in out)
        return out  # type: ignore[return-value]

    def last(self, role: str, name: str) -> Any:
        return self.telemetry(role)[-1].values[name]


# -- PathTarget -----------------------------------------------------------------------------------


def test_path_target_interpolates_and_holds() -> None:
    sc = parse_scenario(EXAMPLE.read_text(encoding="utf-8"))  # 0 → 0.25 (3 s), hold, → 0 (10 s)
    target = PathTarget(sc.master.operator.path)
    assert target(1.5) == pytest.approx((0.125, 0.25 / 3))
    assert target(0.0) == pytest.approx((0.0, 0.25 / 3))
    assert target(3.0) == pytest.approx((0.25, 0.0))
    assert target(5.0) == pytest.approx((0.25, 0.0))
    assert target(9.0) == pytest.approx((0.125, -0.125))
    assert target(9.5) == pytest.approx((0.0625, -0.125))
    assert target(10.0) == (0.0, 0.0)  # held after the last point
    assert target(1e6) == (0.0, 0.0)


def test_path_target_before_the_first_point_and_single_point() -> None:
    late = PathTarget([SimpleNamespace(t=1.0, x=0.5), SimpleNamespace(t=2.0, x=1.0)])
    assert late(0.0) == (0.5, 0.0)
    assert late(1.25) == pytest.approx((0.625, 0.5))
    assert late(3.0) == (1.0, 0.0)
    one = PathTarget([SimpleNamespace(t=0.0, x=-0.2)])
    assert one(0.0) == (-0.2, 0.0)
    assert one(7.0) == (-0.2, 0.0)


# -- physics --------------------------------------------------------------------------------------


def test_the_slave_stops_at_the_wall_and_the_operator_feels_it() -> None:
    sc = make_scenario()
    loop = Loopback(sc)
    loop.run(8.0)
    wall = sc.slave.mass_1dof.environment
    assert wall.kind == "wall"
    f = loop.last("master", "operator_force_N")
    x_s = loop.last("slave", "hand_right_position")[0]
    x = loop.last("master", "hand_right_position")[0]
    assert f > 5.0  # the operator pushes against the wall

    # settled: nothing moves in the last second
    for role in ("master", "slave"):
        xs = [m.values["hand_right_position"][0] for m in loop.telemetry(role)[-50:]]
        assert max(xs) - min(xs) < 1e-5, role
    # the slave rests in the wall, penetrating f / k_wall
    assert x_s > wall.position_m
    assert x_s == pytest.approx(wall.position_m + f / wall.stiffness_N_per_m, abs=1e-4)
    assert loop.last("slave", "environment_force_N") == pytest.approx(-f, rel=1e-3)
    assert loop.last("slave", "master_force_received_N") == pytest.approx(f, rel=1e-3)
    # the master handle rests at x_S + f/K (plus the servo's own f/kp)
    k_adm = sc.master.admittance.stiffness_N_per_m
    kp = sc.master.mass_1dof.position_kp_N_per_m
    assert abs(x - (x_s + f / k_adm)) < 5e-3
    assert x == pytest.approx(x_s + f / k_adm + f / kp, abs=1e-4)
    assert loop.last("master", "x_slave_received_m") == pytest.approx(x_s, abs=1e-6)
    assert loop.last("master", "x_delta_m") == pytest.approx(f / k_adm, abs=1e-4)
    # and the operator's force is its spring toward the 0.25 m it intends
    assert f == pytest.approx(sc.master.operator.stiffness_N_per_m * (0.25 - x), rel=1e-3)
    # the slave position sent is the one in the telemetry
    last_out = loop.published[keys.SLAVE_OUT][-1]
    assert isinstance(last_out, SlaveOut)
    assert last_out.right.position == (x_s, 0.0, 0.0)


def test_without_stiffness_the_operator_does_not_feel_the_wall() -> None:
    sc = make_scenario({"master.admittance.stiffness_N_per_m": 0.0})
    loop = Loopback(sc)
    loop.run(8.0)
    # nothing holds the handle back: it reaches the operator's 0.25 m and the force vanishes
    assert loop.last("master", "hand_right_position")[0] == pytest.approx(0.25, abs=1e-3)
    assert abs(loop.last("master", "operator_force_N")) < 0.2
    x_s = loop.last("slave", "hand_right_position")[0]
    assert x_s > 0.05  # the slave was pushed, and stops when the force goes
    assert loop.last("master", "x_desired_m") == pytest.approx(
        loop.last("master", "x_delta_m") + x_s, abs=1e-6
    )


@pytest.mark.parametrize(("target", "sign"), [(0.25, 1.0), (0.0, -1.0)])
def test_spring_environment_equilibrium(target: float, sign: float) -> None:
    anchor, k_env = 0.10, 300.0
    sc = make_scenario(
        {
            "master.operator.path": [{"t": 0, "x": 0.0}, {"t": 1, "x": target}],
            "slave.mass_1dof.environment": {
                "kind": "spring",
                "position_m": anchor,
                "stiffness_N_per_m": k_env,
                "damping_Ns_per_m": 10.0,
            },
        }
    )
    loop = Loopback(sc)
    loop.run(10.0)
    f = loop.last("master", "operator_force_N")
    x_s = loop.last("slave", "hand_right_position")[0]
    assert sign * f > 1.0  # pushing it out (0.25) or holding it back (0.0) from the anchor
    assert x_s == pytest.approx(anchor + f / k_env, abs=1e-4)
    assert loop.last("slave", "environment_force_N") == pytest.approx(-f, rel=1e-3)
    if target == 0.0:
        assert x_s < anchor  # a spring pulls, a wall would not
    k_adm = sc.master.admittance.stiffness_N_per_m
    kp = sc.master.mass_1dof.position_kp_N_per_m
    x = loop.last("master", "hand_right_position")[0]
    assert x == pytest.approx(x_s + f / k_adm + f / kp, abs=1e-4)


def test_environment_force_laws() -> None:
    wall = SlaveMass1Dof(context("slave", make_scenario()))
    env = wall.p.environment
    k, d = env.stiffness_N_per_m, env.damping_Ns_per_m
    assert wall.environment_force(0.05, 1.0) == 0.0  # no contact before the wall
    assert wall.environment_force(env.position_m, 1.0) == 0.0
    assert wall.environment_force(0.11, 0.0) == pytest.approx(-k * 0.01)
    assert wall.environment_force(0.11, 0.5) == pytest.approx(-k * 0.01 - d * 0.5)
    sc = make_scenario({"slave.mass_1dof.environment.kind": "spring"})
    spring = SlaveMass1Dof(context("slave", sc))
    assert spring.environment_force(0.05, 0.0) == pytest.approx(k * 0.05)
    assert spring.environment_force(0.15, 0.0) == pytest.approx(-k * 0.05)


def test_free_slave_follows_the_operator_force() -> None:
    sc = make_scenario()
    slave = SlaveMass1Dof(context("slave", sc))
    p = sc.slave.mass_1dof
    h = sc.step_ns
    arm = ArmReference(wrench=(4.0, 0, 0, 0, 0, 0), gripper=1.0)
    force = MasterOut(t_ns=0, seq=0, right=arm, left=arm)
    slave.step(0, h, [Inbound(keys.MASTER_OUT, 0, force, force.encode())])
    for k in range(1, 50):  # 1 s (M/B = 25 ms), free motion: v → f/B
        slave.step(k * h, h, [])
    assert slave.r < sc.slave.mass_1dof.environment.position_m
    assert slave.v == pytest.approx(4.0 / p.damping_Ns_per_m, rel=1e-3)


# -- messages -------------------------------------------------------------------------------------


def test_publishing_rate_and_content() -> None:
    sc = make_scenario()
    loop = Loopback(sc)
    loop.run(1.0)
    h = sc.step_ns
    mo = loop.published[keys.MASTER_OUT]
    so = loop.published[keys.SLAVE_OUT]
    assert [m.seq for m in mo] == list(range(50))
    assert [m.t_ns for m in mo] == [(k + 1) * h for k in range(50)]
    assert [m.seq for m in so] == list(range(50))
    assert [m.t_ns for m in so] == [(k + 1) * h for k in range(50)]
    tel = loop.telemetry("master")
    assert len(tel) == 50
    for m, t in zip(mo, tel, strict=True):
        assert isinstance(m, MasterOut)
        assert m.right.wrench[0] == t.values["operator_force_N"]
        assert m.right.wrench[1:] == (0.0,) * 5
        assert m.left.wrench == (0.0,) * 6
        assert m.right.gripper == sc.master.operator.gripper.right
        assert m.t_ns == t.t_ns


def test_master_seq_is_the_last_master_message_applied() -> None:
    # every third master message is lost, so the reference must skip them
    loop = Loopback(make_scenario(), drop=lambda key, m: key == keys.MASTER_OUT and m.seq % 3 == 1)
    loop.run(2.0)
    applied = [(i.due_ns, i.message) for i in loop.delivered["slave"]]
    assert applied
    assert all(m.seq % 3 != 1 for _, m in applied)
    outs = loop.published[keys.SLAVE_OUT]
    for out in outs:
        assert isinstance(out, SlaveOut)
        # applied at a physics tick before the one that ends at out.t_ns
        before = [m for due, m in applied if due < out.t_ns]
        if not before:
            assert (out.master_seq, out.master_t_ns) == (-1, -1)
        else:
            assert (out.master_seq, out.master_t_ns) == (before[-1].seq, before[-1].t_ns)
    assert outs[0].master_seq == -1
    assert {o.master_seq for o in outs} >= {0, 2, 3, 5, 6}
    assert not any(o.master_seq % 3 == 1 for o in outs if o.master_seq >= 0)


# -- safe stop ------------------------------------------------------------------------------------


def test_master_safe_stop_turns_the_motor_off() -> None:
    sc = make_scenario()
    loop = Loopback(sc)
    loop.run(8.0)
    x_before = loop.master.x
    assert x_before < 0.21  # held back by the motor (the wall through K)
    loop.master.safe_stop("test")
    assert loop.master.motor_on is False
    loop.run(3.0)
    # no motor: only the operator acts on the handle, which goes where the operator wants
    assert loop.master.x == pytest.approx(0.25, abs=2e-3)
    assert abs(loop.last("master", "operator_force_N")) < 0.5
    assert loop.master.x_slave == pytest.approx(loop.slave.r, abs=1e-6)


def test_slave_safe_stop_holds_position() -> None:
    sc = make_scenario()
    loop = Loopback(sc)
    loop.run(1.0)  # on the way to the wall, moving
    assert loop.slave.v > 0.01
    loop.slave.safe_stop("test")
    r = loop.slave.r
    assert loop.slave.v == 0.0
    loop.run(3.0)
    assert loop.slave.r == r
    assert loop.slave.f_master > 1.0  # pushed, yet it holds
    positions = [m.right.position[0] for m in loop.published[keys.SLAVE_OUT][-100:]]
    assert positions == [r] * 100  # still publishing, always the same position


# -- rates that are not whole milliseconds --------------------------------------------------------


@pytest.mark.parametrize("hz", [30.0, 60.0, 400.0])
def test_publish_rate_that_is_not_a_whole_number_of_ms(hz: float) -> None:
    sc = make_scenario({"master.mass_1dof.publish_hz": hz, "slave.mass_1dof.publish_hz": hz})
    loop = Loopback(sc)
    loop.run(3.0)
    for key in (keys.MASTER_OUT, keys.SLAVE_OUT):
        n = len(loop.published[key])
        assert abs(n - 3.0 * hz) <= 1, (key, n)
