"""A failed run's report never depends on its figures being drawable."""

from __future__ import annotations

import json
from pathlib import Path

from carsim import cli


def test_a_failed_run_whose_state_cannot_be_plotted_still_has_its_report(tmp_path: Path,
                                                                         capsys) -> None:
    """A start 1e300 m away fails at once and cannot be drawn (matplotlib's transform is
    singular): the report is written all the same, naming the figure left out."""
    path = tmp_path / "huge.toml"
    path.write_text('base = "lane_change"\nhorizon = 2.0\n[initial]\ny = 1e300\n')
    rc = cli.main(["run", str(path), "--no-video", "--plant", "kinematic",
                   "--out", str(tmp_path / "rep")])
    assert rc == 3  # the run failed; its report says where and why
    doc = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    assert doc["status"] == "failed"
    assert "paper_panels.png" in doc["plots_not_drawn"]
    assert not (tmp_path / "rep" / "paper_panels.png").exists()
    assert "Traceback" not in capsys.readouterr().err
