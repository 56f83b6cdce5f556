"""The one place where site kinds are registered.

A *role* is one of the processes of DESIGN.md §2 (``master``, ``slave``,
``network``); a *variant* is the concrete implementation that plays it, chosen
by the scenario (``master.device``, ``slave.robot``; the network has one).
``telewalk site ROLE`` looks the variant up here, so a new device or robot
plugs in by adding one line below, without touching the orchestrator.

Entries are ``"module:Class"`` strings, imported only when a site starts, so
that validating a scenario never imports MuJoCo or CasADi.

The scenario schema (:mod:`sides.scenario`) imports nothing of the project, so it
learns the variants that ``master.device`` and ``slave.robot`` may name from
:func:`validation_context`, which every loading path of ``telewalk`` passes to it.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sides.runtime import Participant
    from sides.scenario import Scenario

ROLES: tuple[str, ...] = ("master", "slave", "network")

_SITES: dict[str, dict[str, str]] = {
    "master": {
        "mhi": "sides.master.site:MasterMhi",
        "mass_1dof": "sides.examples.bilateral_1dof:MasterMass1Dof",
    },
    "slave": {
        "hrp2": "sides.slave.site:SlaveHrp2",
        "mass_1dof": "sides.examples.bilateral_1dof:SlaveMass1Dof",
        "loopback": "sides.examples.loopback:SlaveLoopback",
    },
    "network": {
        "link": "sides.network.site:NetworkSite",
    },
}


def variants(role: str) -> list[str]:
    """Names of the variants registered for ``role`` (empty for an unknown role)."""
    return sorted(_SITES.get(role, {}))


def validation_context() -> dict[str, Any]:
    """The scenario validation context of this version: the variants registered per role.

    Pass it to the scenario's loaders (``load_scenario(path, context=...)``) or to
    ``Scenario.model_validate(data, context=...)`` so that ``master.device`` and
    ``slave.robot`` must name a registered variant.
    """
    from sides.scenario import variants_context  # pydantic: only when a scenario is read

    return variants_context({role: variants(role) for role in ROLES})


def site_class(role: str, variant: str) -> type[Participant]:
    """Import and return the participant class registered as ``role``/``variant``.

    Raises:
        KeyError: with a message naming the role, the variant and what exists.
    """
    if role not in _SITES:
        raise KeyError(f"unknown site role {role!r}; roles are {', '.join(ROLES)}")
    table = _SITES[role]
    if variant not in table:
        raise KeyError(
            f"no {role} site {variant!r} in this version; available: {', '.join(sorted(table))}"
        )
    module_name, _, class_name = table[variant].partition(":")
    return getattr(importlib.import_module(module_name), class_name)


def variant_for(role: str, scenario: Scenario) -> str:
    """The variant that plays ``role`` in ``scenario`` (``master.device``, ``slave.robot``)."""
    if role == "master":
        return str(scenario.master.device)
    if role == "slave":
        return str(scenario.slave.robot)
    if role == "network":
        return "link"
    raise KeyError(f"unknown site role {role!r}; roles are {', '.join(ROLES)}")
