"""Realtime mode's scheduling plan: the CPU partition, the CPU list's parsing, and what a
site process gets (in a child process: the plan changes the scheduling of its caller)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from sides.realtime import (
    CPUS_VARIABLE,
    RealtimePlan,
    cpu_partition,
    format_cpus,
    parse_cpus,
)

from .conftest import ROOT

MS = 1_000_000


def test_the_robot_gets_a_cpu_of_its_own_and_the_rest_share_the_others() -> None:
    parts = cpu_partition(["master", "slave", "network"], {0, 1, 2, 3})
    assert parts["slave"] == {3}
    assert parts["master"] == parts["network"] == {0, 1, 2}
    assert "" not in parts  # the orchestrator is not pinned


def test_no_partition_on_one_cpu_or_without_a_local_robot() -> None:
    assert cpu_partition(["master", "slave", "network"], {0}) == {}
    assert cpu_partition(["master", "network"], {0, 1}) == {}


def test_cpu_lists_round_trip_and_bad_ones_name_the_variable() -> None:
    assert parse_cpus(format_cpus({2, 0})) == {0, 2}
    for bad in ("", "a,b", "-1", "1;2"):
        with pytest.raises(ValueError, match=CPUS_VARIABLE):
            parse_cpus(bad)


def test_the_cheaper_1ms_site_goes_first() -> None:
    plan = RealtimePlan()
    assert plan.priority("network") > plan.priority("master") > 0
    assert plan.priority("anything else") == plan.default_fifo_priority


def _plan_in_child(role: str, tick_ms: int, cpus: str | None) -> dict[str, object]:
    code = (
        "import json, os\n"
        "from sides.realtime import apply_plan\n"
        f"done = apply_plan({role!r}, {tick_ms * MS})\n"
        "print(json.dumps({'done': done, 'policy': os.sched_getscheduler(0),"
        " 'cpus': sorted(os.sched_getaffinity(0))}))\n"
    )
    env = dict(os.environ)
    env.pop(CPUS_VARIABLE, None)
    if cpus is not None:
        env[CPUS_VARIABLE] = cpus
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, check=True
    )
    result: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


@pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="Linux scheduling API")
def test_a_1ms_site_runs_fifo_where_allowed_and_a_5ms_site_does_not() -> None:
    fast = _plan_in_child("master", 1, None)
    if "SCHED_FIFO" in str(fast["done"]):
        assert fast["policy"] == os.SCHED_FIFO
    else:  # no privilege: ordinary scheduling, and the site said so
        assert fast["policy"] == os.SCHED_OTHER
    slow = _plan_in_child("slave", 5, None)
    assert slow["policy"] == os.SCHED_OTHER
    assert "SCHED_FIFO" not in str(slow["done"])


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="Linux affinity API")
def test_a_site_takes_the_cpus_it_is_given_and_keeps_them_on_a_bad_list() -> None:
    first = min(os.sched_getaffinity(0))
    pinned = _plan_in_child("slave", 5, str(first))
    assert pinned["cpus"] == [first]
    kept = _plan_in_child("slave", 5, "not,cpus")
    assert kept["cpus"] == sorted(os.sched_getaffinity(0))
