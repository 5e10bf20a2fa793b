"""The live viewer: says why it cannot open, and never changes the run it shows."""

from __future__ import annotations

import shutil
import subprocess
import sys
import textwrap

import pytest

from carsim.viewer import viewer_unavailable

#: Longest a 2 s run shown at 20x speed may take, viewer start-up included [s].
VIEWER_RUN_TIMEOUT = 120


def test_no_display_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is for Linux (X11 / Wayland)")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    reason = viewer_unavailable()
    assert reason is not None and "DISPLAY" in reason


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("xvfb-run") is None,
                    reason="needs xvfb-run (Debian package xvfb) for a virtual display")
def test_viewed_run_has_the_logs_of_an_unviewed_run() -> None:
    script = textwrap.dedent("""
        import numpy as np
        from carsim.experiment import make_physics_plant, run_scenario
        from carsim.scenario import get_scenario
        from carsim.viewer import ViewedPlant, viewer_unavailable
        assert viewer_unavailable() is None, viewer_unavailable()
        sc = get_scenario("lane_change").with_(horizon=2.0)
        ref = sc.reference.sample_array(np.linspace(0.0, sc.horizon, 200))[:, 0, :]
        shown = []
        def factory(s):
            shown.append(ViewedPlant(make_physics_plant(s), ref, speedup=20.0))
            return shown[0]
        a = run_scenario(sc, "physics", physics_factory=factory).runs["physics"]
        drawn = shown[0]._handle.user_scn.ngeom
        shown[0].close()
        b = run_scenario(sc, "physics").runs["physics"]
        assert drawn == 199, drawn
        for key in ("state", "measured", "compensator", "inputs", "qpos"):
            assert np.array_equal(getattr(a, key), getattr(b, key)), key
        print("ok")
    """)
    out = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", sys.executable,
                          "-c", script], capture_output=True, text=True,
                         timeout=VIEWER_RUN_TIMEOUT)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]


def test_viewer_without_a_display_is_refused_before_anything_runs(
        tmp_path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is for Linux (X11 / Wayland)")
    from carsim.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "never"
    assert main(["run", "lane_change", "--viewer", "--no-video", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--viewer: no display here" in err[0]
    assert not out.exists()  # refused before the simulation and before any output


def test_viewer_needs_the_physics_plant(capsys) -> None:
    from carsim.cli import main

    assert main(["run", "lane_change", "--viewer", "--plant", "kinematic"]) == 2
    assert "add physics to --plant" in capsys.readouterr().err
