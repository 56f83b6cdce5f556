"""Scenario format v1 (orchestrator/scenario.py, DESIGN.md §3)."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest

from orchestrator import scenario as sc
from orchestrator.scenario import (
    Scenario,
    ScenarioError,
    load_scenario,
    load_scenario_text,
    parse_scenario,
    scenario_json_schema,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "scenarios" / "examples" / "bilateral-1dof.yaml"

BASE = """\
schema: telewalk/scenario/v1
name: test
duration_s: 1
seed: 0
master:
  device: mass_1dof
  mass_1dof: {}
slave:
  robot: mass_1dof
  mass_1dof: {}
"""


def scenario(extra: str = "", base: str = BASE) -> Scenario:
    return parse_scenario(base + textwrap.dedent(extra))


def problems(extra: str = "", base: str = BASE) -> list[str]:
    with pytest.raises(ScenarioError) as info:
        scenario(extra, base)
    assert str(info.value) == "\n".join(info.value.problems)
    return info.value.problems


def one_problem(extra: str = "", base: str = BASE) -> str:
    found = problems(extra, base)
    assert len(found) == 1, found
    return found[0]


# ---- the example and the schema file --------------------------------------------------------


def test_example_validates():
    s, text = load_scenario_text(EXAMPLE)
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


def test_schema_file_is_up_to_date():
    committed = json.loads(sc.SCHEMA_PATH.read_text(encoding="utf-8"))
    assert committed == scenario_json_schema(), (
        "run: python -m orchestrator.scenario --write-schema"
    )
    assert committed["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert committed["$id"] and committed["title"]
    assert "schema" in committed["required"] and "schema_id" not in committed["properties"]


def test_example_satisfies_the_json_schema():
    jsonschema = pytest.importorskip("jsonschema")
    yaml = pytest.importorskip("yaml")
    schema = scenario_json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.Draft202012Validator(schema).validate(yaml.safe_load(EXAMPLE.read_text()))


def test_main_writes_schema_and_validates(tmp_path, capsys):
    out = tmp_path / "s.json"
    assert sc.main(["--write-schema", str(out)]) == 0
    assert json.loads(out.read_text()) == scenario_json_schema()
    assert sc.main([str(EXAMPLE)]) == 0
    bad = tmp_path / "bad.yaml"
    bad.write_text(BASE + "mode: sometimes\n")
    assert sc.main([str(bad)]) == 2
    assert "mode" in capsys.readouterr().err


# ---- defaults and helpers --------------------------------------------------------------------


def test_defaults():
    s = scenario()
    assert (s.mode, s.step_ms, s.coupling) == ("lockstep", 20, "end_effector")
    assert (s.launch.master, s.launch.slave, s.launch.network) == ("local",) * 3
    assert s.network.rate_hz == 50 and s.network.rates_hz == {}
    assert s.network.master_to_slave.delay_ms == 140
    assert s.network.slave_to_master.burst_length == 1.0
    assert s.master.admittance.mass_kg == 5.0 and s.master.operator.role == "leader"
    assert s.master.mass_1dof is not None and s.master.mass_1dof.position_kp_N_per_m == 4000
    assert s.slave.collaborator.role == "follower" and s.slave.collaborator.path[0].t == 0
    assert (s.slave.cameras.width, s.slave.cameras.height) == (320, 240)
    assert s.events == []


def test_time_properties():
    s = scenario("step_ms: 20\n", BASE.replace("duration_s: 1", "duration_s: 1.01"))
    assert s.step_ns == 20_000_000
    assert s.duration_ns == 1_010_000_000
    assert s.n_steps == 51  # ceil(1.01 / 0.02)
    assert scenario().n_steps == 50
    assert scenario("step_ms: 20.0\n").step_ms == 20  # a whole float is accepted


def test_events_in_step_groups_by_step_in_file_order():
    s = scenario(
        """\
        events:
          - {t: 0.5, set: {master.operator.gripper.right: 0.1}}
          - {t: 0.0, set: {master.operator.gripper.left: 0.2}}
          - {t: 0.519, set: {master.operator.gripper.right: 0.3}}
          - {t: 0.52, set: {master.operator.gripper.right: 0.4}}
          - {t: 0.06, set: {network.master_to_slave.loss: 0.01}}
          - {t: 1.0, set: {network.master_to_slave.loss: 0.02}}
        """
    )
    assert [e.t for e in s.events_in_step(0)] == [0.0]
    assert [e.t for e in s.events_in_step(3)] == [0.06]  # 0.06 s = exactly 3 h
    assert [e.t for e in s.events_in_step(2)] == []
    assert [e.t for e in s.events_in_step(25)] == [0.5, 0.519]  # file order
    assert [e.t for e in s.events_in_step(26)] == [0.52]
    assert [e.t for e in s.events_in_step(49)] == [1.0]  # t = duration: last step
    assert s.events_in_step(50) == []
    every = [e for k in range(s.n_steps) for e in s.events_in_step(k)]
    assert sorted(every, key=lambda e: e.t) == sorted(s.events, key=lambda e: e.t)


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


# ---- refusals --------------------------------------------------------------------------------


def test_unknown_field():
    p = one_problem("network:\n  master_to_slave: {dealy_ms: 140}\n")
    assert p.startswith("network.master_to_slave.dealy_ms: unknown field")
    assert "did you mean 'delay_ms'" in p and "(line 12)" in p


def test_wrong_type():
    p = one_problem(base=BASE.replace("duration_s: 1", 'duration_s: "ten"'))
    assert p.startswith("duration_s: got 'ten'; expected a number")
    # strict: a number in quotes or a bool is not a number either
    assert one_problem(base=BASE.replace("duration_s: 1", 'duration_s: "10"')).startswith(
        "duration_s: got '10'"
    )
    bool_rate = BASE.replace(
        "robot: mass_1dof\n  mass_1dof: {}", "robot: mass_1dof\n  mass_1dof: {publish_hz: true}"
    )
    assert one_problem(base=bool_rate).startswith("slave.mass_1dof.publish_hz: got True")


def test_yaml_exponent_is_a_number():
    assert scenario("network: {rate_hz: 5e1}\n").network.rate_hz == 50


def test_negative_delay():
    p = one_problem("network:\n  slave_to_master: {delay_ms: -5, jitter_ms: 0}\n")
    assert p.startswith("network.slave_to_master.delay_ms: got -5")
    assert ">= 0" in p


def test_admittance_without_damping_or_stiffness_is_refused():
    """Eq. (8) with B = K = 0 drifts under any force; the FMU refuses it, so does the file."""
    base = BASE.replace(
        "  mass_1dof: {}\nslave:",
        "  mass_1dof: {}\n  admittance: {damping_Ns_per_m: 0, stiffness_N_per_m: 0}\nslave:",
    )
    p = one_problem(base=base)
    assert p.startswith("master.admittance.damping_Ns_per_m: damping and stiffness are both 0")


def test_slave_without_damping_is_refused():
    base = BASE.replace(
        "  robot: mass_1dof\n  mass_1dof: {}",
        "  robot: mass_1dof\n  mass_1dof: {damping_Ns_per_m: 0}",
    )
    p = one_problem(base=base)
    assert p.startswith("slave.mass_1dof.damping_Ns_per_m: got 0")


def test_lockstep_bound():
    p = one_problem("network:\n  master_to_slave: {delay_ms: 10, jitter_ms: 0}\n")
    assert p.startswith("network.master_to_slave:")
    for words in ("delay_ms=10", "jitter_ms=0", "step_ms=20", "smallest allowed delay_ms is 20"):
        assert words in p
    assert "delivered in the step that contains its due time" in p
    # the jitter counts: 140 - 3*45 = 5 < 20
    assert "smallest allowed delay_ms is 155" in one_problem(
        "network:\n  slave_to_master: {delay_ms: 140, jitter_ms: 45}\n"
    )
    # the bound holds exactly, and realtime mode does not need it
    scenario("network:\n  master_to_slave: {delay_ms: 26, jitter_ms: 2}\n")
    scenario("mode: realtime\nnetwork:\n  master_to_slave: {delay_ms: 0, jitter_ms: 0}\n")


def test_jitter_too_big_for_delay():
    p = one_problem("mode: realtime\nnetwork:\n  master_to_slave: {delay_ms: 30, jitter_ms: 20}\n")
    assert p.startswith("network.master_to_slave:")
    assert "delay_ms=30" in p and "jitter_ms=20" in p and "delay_ms - 3*jitter_ms" in p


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


def test_event_after_the_end():
    p = one_problem("events:\n  - {t: 2, set: {master.operator.gripper.right: 0.0}}\n")
    assert p.startswith("events[0].t: got 2.0; expected a time <= duration_s")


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


def test_unknown_rates_key():
    p = one_problem("network: {rates_hz: {master/outt: 100}}\n")
    assert p.startswith("network.rates_hz.master/outt: unknown link key 'master/outt'")
    assert "master/out, slave/out, slave/camera/left, slave/camera/right" in p
    assert scenario("network: {rates_hz: {master/out: 100}}\n").network.rates_hz == {
        "master/out": 100
    }


def test_posture_reflecting_is_refused():
    p = one_problem("coupling: posture_reflecting\n")
    assert p.startswith("coupling:")
    assert "coupling 'posture_reflecting' is not available in this version" in p


def test_unavailable_robot_and_device(monkeypatch):
    # as in this version: only the 1-DOF example (hrp2 and mhi come in later issues)
    monkeypatch.setattr(sc.registry, "variants", lambda role: ["mass_1dof"])
    p = one_problem(base=BASE.replace("robot: mass_1dof\n  mass_1dof: {}", "robot: hrp2"))
    assert p.startswith("slave.robot: 'hrp2' is not available in this version (available: ")
    assert "mass_1dof" in p
    p = one_problem(base=BASE.replace("device: mass_1dof\n  mass_1dof: {}", "device: mhi"))
    assert p.startswith("master.device: 'mhi' is not available in this version")
    assert p.endswith("(available: mass_1dof) (line 6)")


def test_unregistered_variant_is_refused_by_the_real_registry():
    p = one_problem(base=BASE.replace("robot: mass_1dof\n  mass_1dof: {}", "robot: no_such_robot"))
    assert p.startswith("slave.robot: 'no_such_robot' is not available in this version")


def test_available_variants_come_from_the_registry(monkeypatch):
    real = sc.registry.variants
    monkeypatch.setattr(
        sc.registry,
        "variants",
        lambda role: [*real(role), "hrp2"] if role == "slave" else real(role),
    )
    s = scenario(base=BASE.replace("robot: mass_1dof\n  mass_1dof: {}", "robot: hrp2"))
    assert s.slave.robot == "hrp2"


def test_mass_1dof_block_required():
    p = one_problem(base=BASE.replace("  mass_1dof: {}\nslave", "slave"))
    assert p.startswith("master.mass_1dof: required when master.device is 'mass_1dof'")
    p = one_problem(base=BASE.rstrip("\n").removesuffix("  mass_1dof: {}") + "\n")
    assert p.startswith("slave.mass_1dof: required when slave.robot is 'mass_1dof'")


def test_mass_1dof_block_refused_for_other_variants(monkeypatch):
    real = sc.registry.variants
    monkeypatch.setattr(sc.registry, "variants", lambda role: [*real(role), "mhi"])
    p = one_problem(base=BASE.replace("device: mass_1dof", "device: mhi"))
    assert p.startswith("master.mass_1dof: only used when master.device is 'mass_1dof'")


def test_path_rules():
    def with_operator(operator: str) -> str:
        return BASE.replace(
            "  mass_1dof: {}\nslave", f"  mass_1dof: {{}}\n  operator: {operator}\nslave"
        )

    p = one_problem(base=with_operator("{path: []}"))
    assert p.startswith("master.operator.path: got []; expected at least 1 item")
    p = one_problem(base=with_operator("{path: [{t: 0}, {t: 2, x: 1}, {t: 2, x: 0}]}"))
    assert p.startswith("master.operator.path[2].t: got 2.0; expected a time after path[1].t")
    assert "strictly increasing" in p
    path = scenario(base=with_operator("{path: [{t: 0}, {t: 2, x: 1, y: 2, yaw: 0.5}]}"))
    assert path.master.operator.path[1].yaw == 0.5


def test_several_problems_reported_together():
    found = problems(
        """\
        step_ms: 12.5
        network:
          master_to_slave: {dealy_ms: 140, loss: 2}
        events:
          - {t: 0.1, set: {seed: 2}}
        """,
        base=BASE.replace("duration_s: 1", 'duration_s: "ten"').replace("seed: 0", "seed: -1"),
    )
    text = "\n".join(found)
    assert len(found) == 6, found
    for field in (
        "duration_s:",
        "seed:",
        "step_ms:",
        "network.master_to_slave.dealy_ms:",
        "network.master_to_slave.loss:",
        "events[0].set.seed:",
    ):
        assert field in text
    assert "whole number of milliseconds" in text


def test_strict_models():
    cameras = BASE.replace("robot: mass_1dof\n", "robot: mass_1dof\n  cameras: {width: 320.5}\n")
    assert "slave.cameras.width: got 320.5; expected an integer" in one_problem(base=cameras)
    assert "name: got 'Test'" in one_problem(base=BASE.replace("name: test", "name: Test"))
    assert "schema: got 'telewalk/scenario/v2'" in one_problem(
        base=BASE.replace("scenario/v1", "scenario/v2")
    )
    assert "expected a finite number" in one_problem("network: {rate_hz: .inf}\n")
    assert "schema: required field is missing" in one_problem(base=BASE.split("\n", 1)[1])
