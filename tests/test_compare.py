"""Comparing the package versions two recordings were made with (orchestrator/compare.py and
``telewalk compare``): results move with the MuJoCo release, so a comparison says when the
versions differ, and its exit code stays about the content."""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path

import pytest

from orchestrator.cli import EXIT_FAILED, EXIT_OK, _cmd_compare
from orchestrator.compare import NOT_RECORDED, recording_versions, version_differences
from orchestrator.recorder import Recorder, package_versions
from sides.bus import keys
from sides.bus.messages import Grant

from .conftest import ROOT, telewalk, telewalk_command

H_NS = 20_000_000
VERSIONS_A = {"mujoco": "4.2.0", "numpy": "2.4.6", "casadi": "3.8.2", "mcap": "1.6.0"}
VERSIONS_B = {"mujoco": "4.0.1", "numpy": "2.4.6", "casadi": "3.8.2", "mcap": "1.6.0"}


def recording(
    path: Path, versions: dict[str, str] | None, *, steps: int = 3, last_seq: int | None = None
) -> Path:
    """A small recording of grants with ``versions`` as its versions record (none if None);
    ``last_seq`` changes the last grant's content."""
    meta = {"run": {"run_id": "r1", "seed": "1"}}
    if versions is not None:
        meta["versions"] = versions
    rec = Recorder(path, meta)
    try:
        for k in range(steps):
            seq = last_seq if last_seq is not None and k == steps - 1 else k
            grant = Grant(t_ns=k * H_NS, seq=seq, step=k, h_ns=H_NS)
            rec.write(keys.GRANT, grant, grant.encode())
    finally:
        rec.close()
    return path


def compare(a: Path, b: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = _cmd_compare(argparse.Namespace(a=a, b=b))
    out, err = capsys.readouterr()
    return code, out, err


def test_recording_versions_reads_the_record(tmp_path: Path) -> None:
    assert recording_versions(recording(tmp_path / "a.mcap", VERSIONS_A)) == VERSIONS_A
    assert recording_versions(recording(tmp_path / "none.mcap", None)) is None


def test_version_differences_name_the_packages_a_vs_b(tmp_path: Path) -> None:
    a = recording(tmp_path / "a.mcap", VERSIONS_A)
    b = recording(tmp_path / "b.mcap", VERSIONS_B)
    assert version_differences(a, b) == {"mujoco": ("4.2.0", "4.0.1")}
    assert version_differences(b, a) == {"mujoco": ("4.0.1", "4.2.0")}
    assert version_differences(a, a) == {}


def test_a_package_or_record_missing_on_one_side_shows_as_not_recorded(tmp_path: Path) -> None:
    a = recording(tmp_path / "a.mcap", VERSIONS_A)
    fewer = recording(tmp_path / "fewer.mcap", {k: v for k, v in VERSIONS_A.items() if k != "mcap"})
    none = recording(tmp_path / "none.mcap", None)
    assert version_differences(a, fewer) == {"mcap": ("1.6.0", NOT_RECORDED)}
    assert version_differences(none, a) == {k: (NOT_RECORDED, v) for k, v in VERSIONS_A.items()}
    assert version_differences(none, none) == {}


def test_the_recorder_records_the_packages_results_depend_on() -> None:
    versions = package_versions()
    for name in (
        "mujoco",
        "numpy",
        "casadi",
        "scipy",
        "eclipse-zenoh",
        "fmpy",
        "mcap",
        "pydantic",
        "control",
    ):
        assert versions.get(name, NOT_RECORDED) not in (NOT_RECORDED, "not installed"), name


def test_compare_warns_first_and_keeps_the_exit_code(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a = recording(tmp_path / "a.mcap", VERSIONS_A)
    b = recording(tmp_path / "b.mcap", VERSIONS_B)
    code, out, err = compare(a, b, capsys)
    assert code == EXIT_OK and out.strip() == "same"
    assert err.strip() == "warning: recorded with different package versions: mujoco 4.2.0 vs 4.0.1"

    changed = recording(tmp_path / "changed.mcap", VERSIONS_B, last_seq=99)
    code, out, err = compare(a, changed, capsys)
    assert code == EXIT_FAILED and out.strip().endswith("different: 1 channel(s)")
    assert "mujoco 4.2.0 vs 4.0.1" in err


def test_compare_is_silent_about_equal_versions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a = recording(tmp_path / "a.mcap", VERSIONS_A)
    b = recording(tmp_path / "b.mcap", dict(VERSIONS_A))
    code, out, err = compare(a, b, capsys)
    assert (code, out.strip(), err) == (EXIT_OK, "same", "")


def test_compare_command_prints_the_warning_before_the_result(tmp_path: Path) -> None:
    a = recording(tmp_path / "a.mcap", VERSIONS_A)
    b = recording(tmp_path / "b.mcap", VERSIONS_B)
    result = telewalk("compare", str(a), str(b))
    assert result.returncode == EXIT_OK, result.stderr
    assert "mujoco 4.2.0 vs 4.0.1" in result.stderr
    assert result.stdout.strip() == "same"
    # one stream, as on a terminal: the warning comes first
    both = subprocess.run(
        telewalk_command("compare", str(a), str(b)),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        check=False,
    ).stdout.splitlines()
    assert len(both) == 2 and both[0].startswith("warning:") and both[1] == "same"
