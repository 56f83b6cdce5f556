"""The validation context (sides/scenario/context.py): the master devices and robots a
scenario may name are the variants the caller passes (``telewalk`` passes sides.registry's),
and each refusal names the field and what is available."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from sides import registry
from sides.scenario import Scenario, variants_context
from tests.support.scenario import BASE, REGISTRY, one_problem, scenario

HRP2 = BASE.replace("robot: mass_1dof\n  mass_1dof: {}", "robot: hrp2")
MHI = BASE.replace("device: mass_1dof\n  mass_1dof: {}", "device: mhi")


def _registry_plus(role: str, name: str) -> dict:
    """The registry's variants with ``name`` added to ``role``."""
    return variants_context(
        {
            r: [*registry.variants(r), name] if r == role else registry.variants(r)
            for r in registry.ROLES
        }
    )


def test_unavailable_robot_and_device():
    # a version with only the 1-DOF example
    only_1dof = variants_context({"master": ["mass_1dof"], "slave": ["mass_1dof"]})
    p = one_problem(base=HRP2, context=only_1dof)
    assert p.startswith("slave.robot: 'hrp2' is not available in this version (available: ")
    assert "mass_1dof" in p
    p = one_problem(base=MHI, context=only_1dof)
    assert p.startswith("master.device: 'mhi' is not available in this version")
    assert p.endswith("(available: mass_1dof) (line 6)")


def test_unregistered_variant_is_refused_by_the_real_registry():
    p = one_problem(base=BASE.replace("robot: mass_1dof\n  mass_1dof: {}", "robot: no_such_robot"))
    assert p.startswith("slave.robot: 'no_such_robot' is not available in this version")
    assert p.endswith(f"(available: {', '.join(registry.variants('slave'))}) (line 9)")


def test_available_variants_come_from_the_context():
    s = scenario(base=HRP2, context=_registry_plus("slave", "hrp2"))
    assert s.slave.robot == "hrp2"
    s = scenario(
        base=BASE.replace("robot: mass_1dof\n  mass_1dof: {}", "robot: hrp3"),
        context=_registry_plus("slave", "hrp3"),
    )
    assert s.slave.robot == "hrp3"


def test_mass_1dof_block_refused_for_other_variants():
    p = one_problem(
        base=BASE.replace("device: mass_1dof", "device: mhi"),
        context=_registry_plus("master", "mhi"),
    )
    assert p.startswith("master.mass_1dof: only used when master.device is 'mass_1dof'")


def test_the_registry_context_holds_the_registered_variants():
    assert registry.validation_context() == REGISTRY
    for role in ("master", "slave"):
        assert REGISTRY["variants"][role] == registry.variants(role)


def test_without_a_context_the_names_are_not_checked():
    unknown = BASE.replace("robot: mass_1dof\n  mass_1dof: {}", "robot: no_such_robot")
    assert scenario(base=unknown, context={}).slave.robot == "no_such_robot"
    # a role the context leaves out is not checked either
    slave_only = variants_context({"slave": ["mass_1dof"]})
    s = scenario(
        base=BASE.replace("device: mass_1dof\n  mass_1dof: {}", "device: other"), context=slave_only
    )
    assert s.master.device == "other"
    assert "slave.robot: 'no_such_robot'" in one_problem(base=unknown, context=slave_only)


def test_model_validate_takes_the_context():
    doc = {
        "schema": "telewalk/scenario/v1",
        "name": "ctx",
        "duration_s": 1.0,
        "seed": 0,
        "master": {"device": "mass_1dof", "mass_1dof": {}},
        "slave": {"robot": "nope"},
    }
    assert Scenario.model_validate(doc).slave.robot == "nope"
    with pytest.raises(ValidationError, match="'nope' is not available in this version"):
        Scenario.model_validate(doc, context=registry.validation_context())


def test_events_and_overrides_are_checked_against_the_same_context():
    # a robot only the caller's context has: the run's later states keep its variants
    s = scenario(
        "events:\n  - {t: 0.5, set: {network.master_to_slave.loss: 0.01}}\n",
        base=BASE.replace("robot: mass_1dof\n  mass_1dof: {}", "robot: hrp3"),
        context=_registry_plus("slave", "hrp3"),
    )
    assert s.apply_set({"network.master_to_slave.loss": 0.02}).slave.robot == "hrp3"
    assert s.with_overrides(seed=3).slave.robot == "hrp3"
    assert s.smallest_delay_ms == 134
