"""``telewalk table``: the metrics of several runs side by side, and their overlay plot
(orchestrator/table.py)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from orchestrator.report import METRIC_KEYS
from orchestrator.table import NULL, ROWS, TableError, load_run, markdown_table, table

from .conftest import telewalk, write_scenario


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Two 3 s runs of the 1-DOF example (seeds 1 and 2); the second's metrics.json removed,
    so the table computes its metrics from the recording."""
    folder = tmp_path_factory.mktemp("table")
    scenario = write_scenario(folder, duration_s=3, events=[])
    out = {}
    for name, seed in (("one", "1"), ("two", "2")):
        result = telewalk(
            "run", str(scenario), "--out", str(folder / name), "--seed", seed, "--no-progress"
        )
        assert result.returncode == 0, result.stderr[-3000:]
        out[name] = folder / name
    (out["two"] / "metrics.json").unlink()
    return out


def _rows(text: str) -> dict[str, list[str]]:
    rows = {}
    for line in text.splitlines()[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return rows


def test_the_table_of_two_recorded_runs(runs: dict[str, Path], tmp_path: Path) -> None:
    one = json.loads((runs["one"] / "metrics.json").read_text())
    out = tmp_path / "table.md"
    plot = tmp_path / "overlay.png"
    result = telewalk(
        "table", str(runs["one"]), str(runs["two"] / "run.mcap"), "--out", str(out),
        "--plot", str(plot),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    assert out.read_text() == result.stdout
    lines = result.stdout.splitlines()
    assert lines[0] == "| measure | one (bilateral-1dof) | two (bilateral-1dof) |"
    rows = _rows(result.stdout)
    label = ROWS["ee_tracking_rms_m"][0]
    assert rows[label][0] == f"{one['ee_tracking_rms_m']:.4f}"
    assert rows[label][1] != NULL  # computed from the second's recording
    delay_removed = ROWS["ee_tracking_rms_delay_removed_m"][0]
    assert all(cell != NULL for cell in rows[delay_removed])
    assert rows[ROWS["steps_taken"][0]] == [NULL, NULL]  # a 1-DOF slave does not walk
    assert rows["outcome"] == ["completed", "completed"]
    assert len(rows) == len(METRIC_KEYS) + 1  # every key, and the outcome
    assert plot.stat().st_size > 10_000
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_metrics_file_alone_is_a_run_and_old_files_show_dashes(tmp_path: Path) -> None:
    for name, rms in (("a", 0.0153), ("b", 0.0211)):
        (tmp_path / name).mkdir()
        metrics = {"ee_tracking_rms_m": rms, "fell": False, "steps_taken": 97, "outcome": "x"}
        (tmp_path / name / "metrics.json").write_text(json.dumps(metrics))
    text = markdown_table([load_run(tmp_path / "a"), load_run(tmp_path / "b")])
    rows = _rows(text)
    assert rows[ROWS["ee_tracking_rms_m"][0]] == ["0.0153", "0.0211"]
    assert rows[ROWS["fell"][0]] == ["no", "no"]
    assert rows[ROWS["steps_taken"][0]] == ["97", "97"]
    assert rows[ROWS["force_tracking_rms_N"][0]] == [NULL, NULL]  # older than the key
    with pytest.raises(TableError, match=r"no run\.mcap to plot from"):
        table([tmp_path / "a"], plot=tmp_path / "p.png")


def test_bad_inputs_exit_2_naming_them(runs: dict[str, Path], tmp_path: Path) -> None:
    missing = tmp_path / "nowhere"
    empty = tmp_path / "empty"
    empty.mkdir()
    not_json = tmp_path / "broken"
    not_json.mkdir()
    (not_json / "metrics.json").write_text("{not json")
    garbage = tmp_path / "garbage"
    garbage.mkdir()
    (garbage / "run.mcap").write_bytes(b"this is no recording")
    text_file = tmp_path / "notes.txt"
    text_file.write_text("hello")
    for bad, why in (
        (missing, "no such run folder or recording"),
        (empty, "not a run"),
        (not_json, "not a readable metrics file"),
        (garbage, "cannot be read as a telewalk recording"),
        (text_file, "not a run"),
    ):
        result = telewalk("table", str(runs["one"]), str(bad))
        assert result.returncode == 2, (bad, result.stdout, result.stderr)
        assert str(bad) in result.stderr and why in result.stderr
        assert "Traceback" not in result.stderr
    copy = tmp_path / "copy"
    shutil.copytree(runs["one"], copy)
    result = telewalk("table", str(copy), "--plot", str(tmp_path / "no" / "dir" / "p.png"))
    assert result.returncode == 2 and "cannot write the plot" in result.stderr
