"""The master site (master.device: mhi) as the tests and the benchmarks build it: its
scenario, with the mobile haptic interface's admittance and the operator's walk, and the
communication step they step it by."""

from __future__ import annotations

from sides.scenario import Scenario

#: The site's communication step in the tests and the benchmarks, ns.
STEP_NS = 20_000_000


def master_scenario(
    admittance: dict[str, float], path: list[dict[str, float]] | None = None
) -> Scenario:
    """The master site's scenario: the mobile haptic interface with the handles' ``admittance``
    (eq. 8), the operator walking ``path`` (waypoints; None: standing at the origin), a 140 ms
    link each way and a 1-DOF robot."""
    return Scenario.model_validate(
        {
            "schema": "telewalk/scenario/v1",
            "name": "master-site",
            "duration_s": 60,
            "seed": 1,
            "network": {
                "master_to_slave": {"delay_ms": 140, "jitter_ms": 2},
                "slave_to_master": {"delay_ms": 140, "jitter_ms": 2},
            },
            "master": {
                "device": "mhi",
                "admittance": admittance,
                "operator": {"path": path or [{"t": 0, "x": 0.0}]},
            },
            "slave": {"robot": "mass_1dof", "mass_1dof": {}},
        }
    )
