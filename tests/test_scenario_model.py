"""The scenario model (sides/scenario/sections.py, model.py; DESIGN.md §3): defaults, the
run's time arithmetic, and the refusals, each naming the field, the value and what was
expected."""

from __future__ import annotations

from tests.support.scenario import BASE, one_problem, problems, scenario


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


def test_event_after_the_end():
    p = one_problem("events:\n  - {t: 2, set: {master.operator.gripper.right: 0.0}}\n")
    assert p.startswith("events[0].t: got 2.0; expected a time <= duration_s")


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


def test_mass_1dof_block_required():
    p = one_problem(base=BASE.replace("  mass_1dof: {}\nslave", "slave"))
    assert p.startswith("master.mass_1dof: required when master.device is 'mass_1dof'")
    p = one_problem(base=BASE.rstrip("\n").removesuffix("  mass_1dof: {}") + "\n")
    assert p.startswith("slave.mass_1dof: required when slave.robot is 'mass_1dof'")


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
