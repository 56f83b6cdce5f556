"""``telewalk render`` (orchestrator/render.py): a run replayed as a video from its recording."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT, telewalk, write_scenario

STANDING = ROOT / "scenarios" / "examples" / "mhi-hrp2-standing.yaml"


def test_a_missing_recording_exits_2_naming_it(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere" / "run.mcap"
    done = telewalk("render", str(missing), "--out", str(tmp_path / "v.mp4"))
    assert done.returncode == 2
    assert str(missing) in done.stderr and "Traceback" not in done.stderr


@pytest.mark.slow
def test_both_sites_are_replayed_side_by_side_at_the_frame_rate(tmp_path: Path) -> None:
    """A 2 s run of both sites gives 2 s × 25 fps frames, two views wide, and a recording
    without the robot's configuration (the 1-DOF example) is refused with exit 2."""
    import av

    scenario = write_scenario(
        tmp_path, "standing.yaml", source=STANDING, duration_s=2, slave__cameras={"rate_hz": 0}
    )
    run = tmp_path / "run"
    assert telewalk("run", str(scenario), "--out", str(run), "--no-progress").returncode == 0
    video = tmp_path / "run.mp4"
    done = telewalk("render", str(run / "run.mcap"), "--out", str(video))
    assert done.returncode == 0, done.stderr[-2000:]
    with av.open(str(video)) as container:
        frames = [f for f in container.decode(video=0)]
    assert len(frames) in (50, 51)
    assert frames[0].width == 2 * frames[0].height * 4 // 3  # two 4:3 views side by side

    one_dof = tmp_path / "one_dof"
    example = ROOT / "scenarios" / "examples" / "bilateral-1dof.yaml"
    doc = yaml.safe_load(example.read_text())
    doc["duration_s"] = 1
    doc.pop("events", None)
    (tmp_path / "1dof.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    ran = telewalk("run", str(tmp_path / "1dof.yaml"), "--out", str(one_dof), "--no-progress")
    assert ran.returncode == 0
    refused = telewalk("render", str(one_dof / "run.mcap"))
    assert refused.returncode == 2 and "qpos" in refused.stderr
