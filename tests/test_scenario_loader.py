"""Reading scenario files (sides/scenario/loader.py): the example, YAML errors with their
line, duplicate keys, numbers as YAML 1.2 reads them."""

from __future__ import annotations

import pytest

from sides.scenario import ScenarioError, load_scenario, load_scenario_text, parse_scenario
from tests.conftest import EXAMPLE
from tests.support.scenario import BASE, REGISTRY, scenario


def test_example_validates():
    s, text = load_scenario_text(EXAMPLE, context=REGISTRY)
    assert s.name == "bilateral-1dof"
    assert s.source_text == text and text.startswith("#")
    assert s.master.device == "mass_1dof" and s.slave.robot == "mass_1dof"
    assert s.duration_s == 12 and s.seed == 1 and s.mode == "lockstep"
    for link in (s.network.master_to_slave, s.network.slave_to_master):
        assert (link.delay_ms, link.jitter_ms, link.loss) == (140, 2, 0.005)
    path = s.master.operator.path
    assert path[0].x == 0 and any(p.t == 3 and p.x == 0.25 for p in path) and path[-1].x == 0
    assert s.slave.mass_1dof is not None
    assert s.slave.mass_1dof.environment.kind == "wall"
    assert s.slave.mass_1dof.environment.position_m == 0.10
    assert [e.t for e in s.events] == [6]
    assert s.events[0].set["network.master_to_slave.loss"] > 0.005


def test_yaml_exponent_is_a_number():
    assert scenario("network: {rate_hz: 5e1}\n").network.rate_hz == 50


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file") as info:
        load_scenario(tmp_path / "nope.yaml")
    assert "nope.yaml" in str(info.value)


def test_invalid_yaml(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("schema: telewalk/scenario/v1\nname: [test\nseed: 1\n")
    with pytest.raises(ScenarioError, match="YAML syntax error") as info:
        load_scenario(bad)
    assert f"{bad}:" in str(info.value) and "line 2" in str(info.value)


def test_duplicate_key_and_non_mapping():
    with pytest.raises(ScenarioError, match="duplicate key 'seed'"):
        parse_scenario(BASE + "seed: 2\n")
    with pytest.raises(ScenarioError, match="expected a mapping"):
        parse_scenario("- a\n- b\n")
    with pytest.raises(ScenarioError, match="empty document"):
        parse_scenario("")
