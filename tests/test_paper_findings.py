"""The paper's findings (Sec. V-B) as bounds on full runs of ``scenarios/fig6-operator-leads.yaml``,
``scenarios/fig7-collaborator-leads.yaml`` and the harder ``scenarios/hard-link-curve.yaml``
(docs/paper-experiments.md has the numbers and why each bound holds or does not).

Every run is a full one of every process (100 s and 90 s simulated): slow (``--full``). The
cameras are off: they change no physics, and the figures' runs (``telewalk paper``) have them.
The bounds that the runs measured today do not meet are strict ``xfail``: each says what was
measured, and turns into a failure when the code starts to meet it, so the mark goes then.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
import yaml

from .conftest import ROOT, telewalk

FIG6 = "fig6-operator-leads"
FIG7 = "fig7-collaborator-leads"
HARD = "hard-link-curve"
#: The paper's bounds: hand tracking against body deviation, Fig. 7 against Fig. 6, the hard
#: link's tracking against Fig. 7 and its smallest ZMP margin.
MAX_TRACKING_PER_BODY_DEVIATION = 0.3
MAX_FIG7_PER_FIG6_TRACKING = 1.5
MAX_HARD_PER_FIG7_TRACKING = 2.0
MIN_HARD_ZMP_MARGIN_M = 0.01
#: A 100 s scenario at a realtime factor down to about 0.3 on a loaded 2-core machine.
RUN_TIMEOUT_S = 900.0


def _run(folder: Path, name: str, changes: dict[str, Any] | None = None, seed: int = 1) -> dict:
    doc = yaml.safe_load((ROOT / "scenarios" / f"{name}.yaml").read_text())
    doc["slave"]["cameras"] = {"rate_hz": 0}
    doc["seed"] = seed
    for key, value in (changes or {}).items():
        doc["slave"][key] = value
    scenario = folder / f"{name}.yaml"
    scenario.write_text(yaml.safe_dump(doc, sort_keys=False))
    out = folder / "run"
    done = telewalk("run", str(scenario), "--out", str(out), "--no-progress", timeout=RUN_TIMEOUT_S)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def fig6(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return _run(tmp_path_factory.mktemp(FIG6), FIG6)


@pytest.fixture(scope="module")
def fig7(tmp_path_factory: pytest.TempPathFactory) -> dict:
    return _run(tmp_path_factory.mktemp(FIG7), FIG7)


@pytest.mark.slow
@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
def test_both_run_to_the_end_and_the_hands_track_while_the_bodies_deviate(
    fig6: dict, fig7: dict
) -> None:
    for metrics in (fig6, fig7):
        assert metrics["fell"] is False
        assert metrics["sim_time_s"] == pytest.approx(100.0)
        bound = MAX_TRACKING_PER_BODY_DEVIATION * metrics["body_deviation_rms_m"]
        assert metrics["ee_tracking_rms_m"] <= bound


@pytest.mark.slow
@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
@pytest.mark.xfail(
    strict=True,
    reason="measured 1.55 (0.0212 / 0.0137 m): the following operator's drag adds to the "
    "link's lag where the leading operator's pull cancels it (docs/paper-experiments.md)",
)
def test_fig7_tracks_the_hands_equally_good(fig6: dict, fig7: dict) -> None:
    assert fig7["ee_tracking_rms_m"] <= MAX_FIG7_PER_FIG6_TRACKING * fig6["ee_tracking_rms_m"]


@pytest.mark.slow
@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
def test_fig6_body_oscillates_more_than_fig7(fig6: dict, fig7: dict) -> None:
    """Holds with the person model's leader damping; it flips on both sides of it, so the
    docs do not count it as shown (docs/paper-experiments.md)."""
    key = "body_oscillation_band_power_m2"
    assert fig6[key] > fig7[key] > 0.0


@pytest.mark.slow
@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
def test_the_share_of_opposite_body_velocities_and_the_link_energy_are_reported(
    fig6: dict, fig7: dict
) -> None:
    assert 0.0 <= fig6["body_velocity_opposite_share"] <= 1.0
    for metrics in (fig6, fig7):
        assert math.isfinite(metrics["passivity_energy_min_J"])
        assert 0.0 <= metrics["passivity_negative_share"] <= 1.0


#: The hard link's runs whose bounds were not met when measured, and what was measured.
_HARD_MISSES = {
    ("preview", 1): "tracking 0.0438 m against 2 × 0.0212",
    ("preview", 2): "tracking 0.0443 m against 2 × 0.0212",
    ("preview", 3): "tracking 0.0441 m against 2 × 0.0212",
    ("mpc", 2): "smallest ZMP margin 0.0086 m",
}


def _hard_cases() -> list[Any]:
    cases = []
    for generator in ("preview", "mpc"):
        for seed in (1, 2, 3):
            miss = _HARD_MISSES.get((generator, seed))
            marks = [pytest.mark.xfail(strict=True, reason=miss)] if miss else []
            cases.append(pytest.param(generator, seed, marks=marks, id=f"{generator}-{seed}"))
    return cases


@pytest.mark.slow
@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
@pytest.mark.parametrize(("generator", "seed"), _hard_cases())
def test_the_robot_and_the_following_operator_hold_on_the_hard_link(
    tmp_path: Path, fig7: dict, generator: str, seed: int
) -> None:
    metrics = _run(tmp_path, HARD, {"pattern_generator": generator}, seed=seed)
    assert metrics["fell"] is False
    assert metrics["zmp_margin_min_m"] >= MIN_HARD_ZMP_MARGIN_M
    assert metrics["ee_tracking_rms_m"] <= MAX_HARD_PER_FIG7_TRACKING * fig7["ee_tracking_rms_m"]
