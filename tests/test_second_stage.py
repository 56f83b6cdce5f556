"""Tests of the preview control's second stage (sides/slave/walking/second_stage.py)."""

from __future__ import annotations

import numpy as np
import pytest

from sides.slave.robot import HumanoidModel
from sides.slave.walking.config import PreviewConfig, WalkingConfig
from sides.slave.walking.footsteps import Footprint
from sides.slave.walking.preview_generator import PreviewGenerator
from sides.slave.walking.second_stage import LegMasses, leg_masses, multibody_zmp

DT_S = 0.005
G = 9.81
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
COM0 = (0.005, 0.0, 0.81)
HALF_WIDTH_M = 0.095
STRIDE_M = 0.2
WALK_S = 4.0
RUN_S = 12.0


@pytest.fixture(scope="module")
def masses() -> LegMasses:
    return leg_masses(HumanoidModel())


def test_the_shanks_of_the_model_weigh_a_few_kilograms_each(masses: LegMasses) -> None:
    """The subtree below the knee of an HRP-2-class leg (the paper: about 10 kg per leg with
    the thigh) and the whole robot's mass (58 kg)."""
    assert 2.0 < masses.shank_mass_kg < 6.0
    assert masses.total_mass_kg == pytest.approx(58.0, rel=0.05)
    for side in ("right", "left"):
        offset = masses.shank_offset_m[side]
        assert 0.05 < offset[2] < 0.4  # the shank's CoM above its sole
        assert abs(offset[0]) < 0.05 and abs(offset[1]) < 0.05


def test_the_multibody_zmp_at_rest_is_under_the_com(masses: LegMasses) -> None:
    soles = {"right": np.array([0.1, -0.1, 0.0]), "left": np.array([-0.2, 0.1, 0.0])}
    zero = {side: np.zeros(3) for side in soles}
    com = np.array([0.03, -0.02, 0.8])
    p = multibody_zmp(com, np.zeros(3), soles, zero, masses, G)
    assert p == pytest.approx(com[:2], abs=1e-12)


def test_a_swinging_foot_moves_the_multibody_zmp_against_its_acceleration(
    masses: LegMasses,
) -> None:
    """A shank accelerated forward with the CoM at rest: the body accelerates backward,
    higher up, so the ZMP moves forward, by m_s a (z_b − z_s) / (M g)."""
    soles = {"right": np.zeros(3), "left": np.array([0.0, 0.19, 0.0])}
    accs = {"right": np.array([5.0, 0.0, 0.0]), "left": np.zeros(3)}
    com = np.array([0.0, 0.095, 0.8])
    p = multibody_zmp(com, np.zeros(3), soles, accs, masses, G)
    m_s, total = masses.shank_mass_kg, masses.total_mass_kg
    z_s = {side: soles[side][2] + masses.shank_offset_m[side][2] for side in soles}
    z_b = (total * com[2] - m_s * sum(z_s.values())) / (total - 2 * m_s)
    shift = m_s * accs["right"][0] * (z_b - z_s["right"]) / (total * G)
    assert shift > 0.01
    assert p[0] == pytest.approx(com[0] + shift, abs=1e-9)
    assert p[1] == pytest.approx(com[1], abs=1e-9)


def _generator(config: WalkingConfig, masses: LegMasses | None) -> PreviewGenerator:
    return PreviewGenerator(
        Footprint(0.0, -HALF_WIDTH_M, 0.0, "right", 0.0),
        Footprint(0.0, HALF_WIDTH_M, 0.0, "left", 0.0),
        COM0,
        {"right": IDENTITY, "left": IDENTITY},
        0.0,
        DT_S,
        G,
        config,
        leg_masses=masses,
    )


def _walk(config: WalkingConfig, masses: LegMasses | None):
    pg = _generator(config, masses)
    refs = []
    for k in range(round(RUN_S / DT_S)):
        pg.request(STRIDE_M if k * DT_S < WALK_S else 0.0, 0.0, 0.0)
        refs.append(pg.step())
    return refs


@pytest.fixture(scope="module")
def stage_one_walk():
    return _walk(WalkingConfig(), None)


@pytest.fixture(scope="module")
def two_stage_walk(masses: LegMasses):
    return _walk(WalkingConfig(preview=PreviewConfig(second_stage=True)), masses)


def _multibody_error_rms_m(refs, masses: LegMasses) -> float:
    """RMS of p_ref − p_mb over the walk: the three-mass ZMP of the references' CoM and feet."""
    com = np.array([r.com_m for r in refs])
    feet = {s: np.array([r.feet[s].position for r in refs]) for s in ("right", "left")}
    com_acc = np.gradient(np.gradient(com, DT_S, axis=0), DT_S, axis=0)
    feet_acc = {s: np.gradient(np.gradient(f, DT_S, axis=0), DT_S, axis=0) for s, f in feet.items()}
    errors = []
    for k in range(2, len(refs) - 2):
        p = multibody_zmp(
            com[k],
            com_acc[k],
            {s: feet[s][k] for s in feet},
            {s: feet_acc[s][k] for s in feet},
            masses,
            G,
        )
        errors.append(refs[k].zmp_m - p)
    return float(np.sqrt(np.mean(np.sum(np.square(errors), axis=1))))


def test_the_second_stage_brings_the_multibody_zmp_onto_the_reference(
    masses: LegMasses, stage_one_walk, two_stage_walk
) -> None:
    """Stage one alone leaves the three-mass ZMP ~1.5 cm RMS off the reference (the swing legs);
    with the second stage (measured 0.13 cm) it is at least four times closer. Both walks end
    at rest over the last footprints."""
    one, two = stage_one_walk, two_stage_walk
    before, after = _multibody_error_rms_m(one, masses), _multibody_error_rms_m(two, masses)
    assert before > 0.005
    assert after < before / 4
    for refs in (one, two):
        assert not refs[-1].walking
        right, left = refs[-1].feet["right"].position, refs[-1].feet["left"].position
        centre = (right[:2] + left[:2]) / 2 + np.array(COM0[:2])
        assert refs[-1].com_m[:2] == pytest.approx(centre, abs=2e-3)
        assert right[0] > 0.5  # walked (the second stage starts a preview later)


def test_the_second_stage_starts_a_walk_a_preview_later(stage_one_walk, two_stage_walk) -> None:
    """Stage one runs one preview ahead of the robot: the first lift-off comes two previews
    (and the double support) after the request instead of one."""

    def first_lift_s(refs) -> float:
        for k, r in enumerate(refs):
            if not (r.feet["right"].in_contact and r.feet["left"].in_contact):
                return k * DT_S
        raise AssertionError("no step")

    delay = first_lift_s(two_stage_walk) - first_lift_s(stage_one_walk)
    assert delay == pytest.approx(WalkingConfig().preview.preview_s, abs=2 * DT_S)


def test_standing_with_the_second_stage_nothing_moves(masses: LegMasses) -> None:
    pg = _generator(WalkingConfig(preview=PreviewConfig(second_stage=True)), masses)
    for _ in range(round(2.0 / DT_S)):
        ref = pg.step()
        assert ref.com_m == pytest.approx(COM0, abs=1e-9)


def test_the_second_stage_needs_the_leg_masses() -> None:
    with pytest.raises(ValueError, match="leg_masses"):
        _walk(WalkingConfig(preview=PreviewConfig(second_stage=True)), None)
