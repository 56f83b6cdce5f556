"""Dotted-path changes (sides/scenario/overrides.py): ``Scenario.apply_set``, the command-line
overrides, and what an event may set, checked in the state it lands in."""

from __future__ import annotations

import pytest

from sides.scenario import ScenarioError
from tests.support.scenario import one_problem, scenario


def test_apply_set_returns_new_validated_scenario():
    s = scenario()
    t = s.apply_set(
        {
            "network.master_to_slave.loss": 0.2,
            "master.operator.gripper.right": 0.0,
            "network.rates_hz.slave/camera/left": 2,
            "slave.mass_1dof.environment.kind": "spring",
        }
    )
    assert t.network.master_to_slave.loss == 0.2
    assert t.master.operator.gripper.right == 0.0
    assert t.network.rates_hz == {"slave/camera/left": 2}
    assert t.slave.mass_1dof is not None and t.slave.mass_1dof.environment.kind == "spring"
    assert s.network.master_to_slave.loss == 0.005  # the original is unchanged
    assert s.network.rates_hz == {}


def test_apply_set_validates():
    s = scenario()
    with pytest.raises(ScenarioError) as info:
        s.apply_set({"network.master_to_slave.loss": 1.5, "seed": 3, "master.nope": 1})
    text = str(info.value)
    assert "network.master_to_slave.loss: got 1.5; expected a number < 1" in text
    assert "seed cannot be changed by an event" in text
    assert "master.nope" in text and "no such field" in text
    assert len(info.value.problems) == 3
    with pytest.raises(ScenarioError, match=r"network\.master_to_slave.*smallest allowed"):
        s.apply_set({"network.master_to_slave.delay_ms": 10})
    with pytest.raises(ScenarioError, match="non-empty mapping"):
        s.apply_set({})


def test_with_overrides():
    s = scenario()
    t = s.with_overrides(mode="realtime", seed=7)
    assert (t.mode, t.seed) == ("realtime", 7)
    assert (s.mode, s.seed) == ("lockstep", 0)
    assert s.with_overrides().to_data() == s.to_data()
    short = scenario("mode: realtime\nnetwork: {master_to_slave: {delay_ms: 0, jitter_ms: 0}}\n")
    with pytest.raises(ScenarioError, match=r"network\.master_to_slave"):
        short.with_overrides(mode="lockstep")
    with pytest.raises(ScenarioError, match="seed: got -1"):
        s.with_overrides(seed=-1)


@pytest.mark.parametrize("field", ["seed", "mode", "duration_s", "step_ms", "slave.robot"])
def test_event_may_not_set_fixed_fields(field):
    p = one_problem(f"events:\n  - {{t: 0.5, set: {{{field}: 1}}}}\n")
    assert p.startswith("events[0].set")
    assert f"{field} cannot be changed by an event" in p


def test_event_may_not_set_a_block_holding_a_fixed_field():
    p = one_problem("events:\n  - {t: 0.5, set: {master: {device: mhi}}}\n")
    assert "master cannot be changed by an event" in p and "master.device" in p
    assert "launch.master cannot be changed" in one_problem(
        "events:\n  - {t: 0.5, set: {launch.master: attach}}\n"
    )


def test_event_bad_path():
    p = one_problem("events:\n  - {t: 0.5, set: {network.master_to_slave.los: 0.1}}\n")
    assert p.startswith("events[0].set['network.master_to_slave.los']:")
    assert "has no field 'los'" in p and "did you mean 'loss'" in p
    assert "not a dotted path" in one_problem("events:\n  - {t: 0.5, set: {network..loss: 0.1}}\n")
    p = one_problem("events:\n  - {t: 0.5, set: {master.operator.path.3.x: 0.1}}\n")
    assert p.startswith("events[0].set['master.operator.path.3.x']: no such field")


def test_event_bad_value():
    p = one_problem("events:\n  - {t: 0.5, set: {master.operator.gripper.right: open}}\n")
    assert p.startswith("events[0].set['master.operator.gripper.right']: got 'open'")
    assert "expected a number" in p
    p = one_problem("events:\n  - {t: 0.5, set: {network.master_to_slave.loss: 1.5}}\n")
    assert "got 1.5; expected a number < 1" in p
    p = one_problem("events:\n  - {t: 0.5, set: {network.rates_hz.slave/camera/middle: 1}}\n")
    assert "unknown link key 'slave/camera/middle'" in p


def test_event_values_are_checked_in_the_state_they_land_in():
    # each is fine alone; the second breaks the lockstep bound once the first has happened
    p = one_problem(
        """\
        events:
          - {t: 0.8, set: {network.master_to_slave.delay_ms: 30}}
          - {t: 0.2, set: {network.master_to_slave.jitter_ms: 5}}
        """
    )
    assert p.startswith("events[0].set['network.master_to_slave.delay_ms']:")
    assert "smallest allowed delay_ms is 35" in p
