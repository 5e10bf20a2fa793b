"""Speed of carsim.render on this machine: render settings, x264 presets, a full video.

Run with carsim installed (``pip install -e .``), or with ``PYTHONPATH`` pointing at a
checkout::

    python benchmarks/render_speed.py            # tables + a full 3001-frame video
    python benchmarks/render_speed.py --no-full  # tables only (~1 min)
    python benchmarks/render_speed.py --quick    # default and no-MSAA rows, one preset (~15 s)
    python benchmarks/render_speed.py --video-only  # only the full 3001-frame video
    python benchmarks/render_speed.py --layers   # CPU ms per frame of each 2-D layer part
    python benchmarks/render_speed.py --overlay  # the 2-D layer against the bare frame

``--video-only`` also runs against another checkout (``PYTHONPATH=/other/checkout``), so
that two versions of :mod:`carsim.render` can be timed in turn on a loaded machine.

Prints three tables (Markdown):

1. render frames/s at 640 x 480 for quality settings (MSAA, floor reflection, sky,
   shadows), chase and overview cameras, with CPU milliseconds per frame (all threads of
   this process: Mesa's llvmpipe rasterizes on every core);
2. x264 encode frames/s and bitrate for presets, fed with frames rendered here;
3. the projected and the measured wall time of the 100 s parking video (30 frame/s,
   3001 frames) with the defaults, :data:`carsim.render.DEFAULT_QUALITY`, the goal shown,
   and the CPU time per frame of this process (rendering, overlay, inset, chart) and of
   the encoder (ffmpeg, a child process).

The run to render is synthetic (the MuJoCo plant may not be there): the ideal kinematic
closed loop of the paper's parking scenario, and a "physics" copy of it displaced sideways
by up to 5 cm, posed with :func:`carsim.render.qpos_from_states`. Rendering cost depends
on the scene, not on where the poses come from. Each rate is the best of three batches,
since other processes share the machine; the load average is printed with the tables.
"""

from __future__ import annotations

import argparse
import inspect
import math
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from carsim.kinematic_plant import KinematicPlant
from carsim.render import (
    DEFAULT_QUALITY,
    RenderQuality,
    RenderUnavailableError,
    TrajectoryRenderer,
    frame_times,
    qpos_from_states,
    render_video,
)
from carsim.scenario import get_scenario
from carsim.simulate import run_sampled
from carsim.trajectory import Trajectory

#: Frames per timed batch of the render table, and batches (best one counts).
BATCH_FRAMES = 30
BATCHES = 3
#: Frames fed to each encoder preset (rendered once, distinct, spread over the run).
ENCODE_FRAMES = 300
#: Full video only if its projected wall time is below this [s] (keeps the benchmark short).
FULL_VIDEO_LIMIT = 90.0
#: Sideways displacement of the synthetic physics run from the ideal one [m].
SYNTHETIC_OFFSET = 0.05

RENDER_SETTINGS: list[tuple[str, RenderQuality]] = [
    ("scene.xml as is: MSAA 4, reflection, sky", RenderQuality(msaa=4, reflections=True,
                                                               skybox=True)),
    ("  + shadows (light casts)", RenderQuality(msaa=4, reflections=True, skybox=True,
                                                shadows=True)),
    ("MSAA 4, sky", RenderQuality(msaa=4, skybox=True)),
    ("MSAA 4 (default)", DEFAULT_QUALITY),
    ("MSAA 2", RenderQuality(msaa=2)),
    ("no MSAA", RenderQuality(msaa=0)),
    ("no MSAA, shadows", RenderQuality(msaa=0, shadows=True)),
]
PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "medium")
#: Rows of the render table with ``--quick``.
QUICK_SETTINGS = ("MSAA 4 (default)", "no MSAA")
#: Frames fed to the encoder with ``--quick`` (the default preset only).
QUICK_ENCODE_FRAMES = 100


def parking_runs(synthetic: bool) -> tuple[Trajectory, Trajectory, str]:
    """(physics run with qpos, ideal kinematic run, description) of the 100 s parking.

    The MuJoCo plant's run when it logs ``qpos`` (and ``synthetic`` is false); otherwise the
    kinematic run displaced sideways in proportion to its speed (up to
    :data:`SYNTHETIC_OFFSET`), like a slipping car that parks when the ideal one does.
    """
    sc = get_scenario("parking")
    if not synthetic:
        from carsim.experiment import run_scenario

        runs = run_scenario(sc, "both").runs
        if runs["physics"].qpos is not None:
            return runs["physics"], runs["kinematic-sampled"], "MuJoCo plant run"
    kin = run_sampled(sc.controller(), KinematicPlant(sc.params), sc.initial, sc.u1, sc.p1,
                      sc.horizon, sc.control_period, "kinematic-sampled")
    st = kin.state.copy()
    speed = np.abs(kin.u1)
    d = SYNTHETIC_OFFSET * speed / max(float(speed.max()), 1e-9)
    st[:, 0] -= np.sin(st[:, 2]) * d
    st[:, 1] += np.cos(st[:, 2]) * d
    phys = replace(kin, label="physics", state=st, measured=st.copy(),
                   qpos=qpos_from_states(st))
    return phys, kin, "synthetic run (kinematic run displaced sideways)"


def cpu_seconds() -> float:
    t = os.times()
    return t.user + t.system


def render_rate(phys: Trajectory, ghost: Trajectory, quality: RenderQuality,
                camera: str) -> tuple[float, float]:
    """(frames/s wall, CPU ms/frame), best of :data:`BATCHES`, at 640 x 480."""
    times = frame_times(0.0, float(phys.t[-1]), 30.0)
    with TrajectoryRenderer(phys, ghost=ghost, camera=camera, quality=quality,
                            reuse=False) as r:
        r.frame(float(times[0]))  # warm-up: shader compilation, texture upload
        best_wall = best_cpu = float("inf")
        for b in range(BATCHES):
            picks = times[(b + np.arange(BATCH_FRAMES) * 97) % times.size]
            w0, c0 = time.perf_counter(), cpu_seconds()
            for tq in picks:
                r.frame(float(tq))
            best_wall = min(best_wall, (time.perf_counter() - w0) / BATCH_FRAMES)
            best_cpu = min(best_cpu, (cpu_seconds() - c0) / BATCH_FRAMES)
    return 1.0 / best_wall, 1000.0 * best_cpu


def encode_rate(frames: list[np.ndarray], preset: str, crf: int) -> tuple[float, float]:
    """(frames/s, kbit per second of 30 frame/s video) of x264 on ``frames``."""
    import imageio_ffmpeg

    h, w = frames[0].shape[:2]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "enc.mp4"
        t0 = time.perf_counter()
        gen = imageio_ffmpeg.write_frames(
            str(path), (w, h), fps=30, codec="libx264", pix_fmt_out="yuv420p", quality=None,
            macro_block_size=2, ffmpeg_log_level="error",
            output_params=["-preset", preset, "-crf", str(crf)])
        gen.send(None)
        for f in frames:
            gen.send(f)
        gen.close()
        dt = time.perf_counter() - t0
        kbit_s = path.stat().st_size * 8 / 1000 / (len(frames) / 30.0)
    return len(frames) / dt, kbit_s


def full_video(phys: Trajectory, ghost: Trajectory) -> str:
    """Render the 100 s parking video with the defaults; one line of figures."""
    kwargs: dict[str, object] = {}
    if "goal" in inspect.signature(render_video).parameters:  # older versions lack it
        kwargs["goal"] = get_scenario("parking").reference.goal
    with tempfile.TemporaryDirectory() as tmp:
        c0, k0 = cpu_seconds(), os.times()
        info = render_video(phys, Path(tmp) / "parking.mp4", ghost=ghost, progress=False,
                            title="parking", **kwargs)  # type: ignore[arg-type]
        k1 = os.times()
        cpu = cpu_seconds() - c0
        enc = (k1.children_user + k1.children_system) - (k0.children_user + k0.children_system)
        size = info.path.stat().st_size
    return (f"Measured: {info.frames} frames ({info.drawn_frames} drawn, the rest repeat a"
            f" parked car) in {info.wall_time:.1f} s wall ({info.throughput:.1f} frame/s end"
            f" to end; posing, drawing and 2-D layer {info.render_seconds:.1f} s, waiting for"
            f" the encoder {info.encode_wait:.1f} s); CPU {1000 * cpu / info.frames:.1f}"
            f" ms/frame in this process, {1000 * enc / info.frames:.1f} ms/frame in the"
            f" encoder; file {size / 1e6:.1f} MB; load average"
            f" {os.getloadavg()[0]:.2f}.")


#: Frames timed per part of the 2-D layer by ``--layers``.
LAYER_FRAMES = 300


def layer_costs(phys: Trajectory, ghost: Trajectory) -> str:
    """CPU ms per frame of the text panel and legend, the inset and the strip chart."""
    with TrajectoryRenderer(phys, ghost=ghost, camera="chase",
                            goal=get_scenario("parking").reference.goal) as r:
        img = r.frame(8.0)
        ov, inset, chart = r.overlay, r.inset, r.chart
        assert ov is not None and inset is not None and chart is not None
        times = np.linspace(0.0, float(phys.t[-1]), LAYER_FRAMES)
        parts = {
            "text panel and legend": lambda t: ov.draw(img, t, 0.01, 0.001, 0.3),
            "deviation inset": lambda t: inset.draw(img, (460, 8), *r._interp.weights(t)),
            "strip chart": lambda t: chart.draw(img, (460, 190), t),
        }
        out = []
        for name, draw in parts.items():
            c0 = time.process_time()
            for tq in times:
                draw(float(tq))
            out.append(f"{name} {1000 * (time.process_time() - c0) / LAYER_FRAMES:.2f}")
    return f"2-D layer, CPU ms/frame over {LAYER_FRAMES} frames: " + ", ".join(out)


#: Rounds of ``--overlay``: each times a batch of bare frames, then the same frames with the
#: 2-D layer, then that layer alone (interleaved); the best round of each counts.
OVERLAY_ROUNDS = 7


def overlay_cost(phys: Trajectory, ghost: Trajectory) -> str:
    """Wall and CPU ms per drawn chase frame: bare (no 2-D layer), with the 2-D layer, the
    layer alone on a rendered frame, and bare without the ideal car (its wire boxes),
    interleaved; the layer's share of a frame.

    CPU: this process's clock (all its threads, llvmpipe's included), at the clock's full
    resolution; the layer alone runs on the calling thread only, so its CPU time is the
    figure least disturbed by other tenants of the machine."""
    goal = get_scenario("parking").reference.goal
    times = frame_times(0.0, float(phys.t[-1]), 30.0)
    with TrajectoryRenderer(phys, ghost=ghost, camera="chase", goal=goal, reuse=False) as full, \
            TrajectoryRenderer(phys, ghost=ghost, camera="chase", goal=goal, reuse=False,
                               overlay=False) as bare, \
            TrajectoryRenderer(phys, camera="chase", goal=goal, reuse=False,
                               overlay=False) as alone:
        img = bare.frame(float(times[0]))  # warm-up of the GL contexts
        full.frame(float(times[0]))
        alone.frame(float(times[0]))
        runs = {"bare": lambda tq: bare.frame(tq), "with layer": lambda tq: full.frame(tq),
                "layer alone": lambda tq: full._draw_2d(img, tq),
                "bare, no ideal car": lambda tq: alone.frame(tq)}
        best = {name: [math.inf, math.inf] for name in runs}
        for b in range(OVERLAY_ROUNDS):
            picks = times[(b + np.arange(BATCH_FRAMES) * 97) % times.size]
            for name, fn in runs.items():
                w0, c0 = time.perf_counter(), time.process_time()
                for tq in picks:
                    fn(float(tq))
                wall = (time.perf_counter() - w0) / BATCH_FRAMES
                cpu = (time.process_time() - c0) / BATCH_FRAMES
                best[name] = [min(best[name][0], wall), min(best[name][1], cpu)]
    (bw, bc), (fw, fc), (lw, lc) = best["bare"], best["with layer"], best["layer alone"]
    gw, gc = best["bare, no ideal car"]
    return (f"2-D layer, chase 640 x 480, best of {OVERLAY_ROUNDS} interleaved rounds of"
            f" {BATCH_FRAMES} drawn frames (load {os.getloadavg()[0]:.1f}): bare frame"
            f" {1e3 * bw:.2f} ms wall / {1e3 * bc:.2f} ms CPU, with the layer {1e3 * fw:.2f} /"
            f" {1e3 * fc:.2f} ms: +{1e3 * (fw - bw):.2f} ms wall"
            f" ({(fw - bw) / bw:.1%} of the bare frame), +{1e3 * (fc - bc):.2f} ms CPU; the"
            f" layer alone {1e3 * lw:.2f} ms wall ({lw / bw:.1%}), {1e3 * lc:.2f} ms CPU"
            f" ({lc / bc:.1%}); the ideal car's wire boxes {1e3 * (bw - gw):.2f} ms wall,"
            f" {1e3 * (bc - gc):.2f} ms CPU (bare frame without it: {1e3 * gw:.2f} /"
            f" {1e3 * gc:.2f} ms)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-full", action="store_true", help="skip the full 3001-frame video")
    ap.add_argument("--quick", action="store_true",
                    help=f"only the rows {', '.join(QUICK_SETTINGS)}, the default preset on"
                         f" {QUICK_ENCODE_FRAMES} frames, no full video")
    ap.add_argument("--out", type=Path, help="also write the tables to this file")
    ap.add_argument("--synthetic", action="store_true",
                    help="use a synthetic run even if the MuJoCo plant logs qpos")
    ap.add_argument("--video-only", action="store_true",
                    help="only the full 3001-frame parking video (wall and CPU time)")
    ap.add_argument("--layers", action="store_true",
                    help="only the CPU time per frame of each part of the 2-D layer")
    ap.add_argument("--overlay", action="store_true",
                    help="only the 2-D layer's cost against the bare frame (interleaved)")
    args = ap.parse_args(argv)
    lines: list[str] = []
    if args.layers:
        phys, ghost, _ = parking_runs(args.synthetic)
        print(layer_costs(phys, ghost))
        return 0
    if args.overlay:
        phys, ghost, _ = parking_runs(args.synthetic)
        print(overlay_cost(phys, ghost))
        return 0
    if args.video_only:
        phys, ghost, what = parking_runs(args.synthetic)
        import carsim.render

        print(f"{carsim.render.__file__} ({what}):")
        print(full_video(phys, ghost), flush=True)
        return 0

    def emit(text: str = "") -> None:
        print(text, flush=True)
        lines.append(text)

    phys, ghost, what = parking_runs(args.synthetic)
    emit(f"# carsim.render speed ({os.cpu_count()} CPUs, load average at start"
         f" {' '.join(f'{v:.2f}' for v in os.getloadavg())})")
    emit()
    emit(f"Scene: the 100 s parking scenario, {what}, with the ideal run as ghost.")
    emit()
    emit("## Render, 640 x 480, parking run (best of 3 x 30 frames)")
    emit()
    emit("| setting | chase frame/s | chase CPU ms/frame | overview frame/s |")
    emit("|---|---:|---:|---:|")
    rates: dict[str, float] = {}
    try:
        for label, q in RENDER_SETTINGS:
            if args.quick and label not in QUICK_SETTINGS:
                continue
            fps_c, cpu_c = render_rate(phys, ghost, q, "chase")
            fps_o, _ = render_rate(phys, ghost, q, "overview")
            rates[label] = fps_c
            emit(f"| {label} | {fps_c:.1f} | {cpu_c:.1f} | {fps_o:.1f} |")
    except RenderUnavailableError as err:
        emit(f"rendering unavailable: {err}")
        return 1
    emit()
    base = rates["MSAA 4 (default)"]
    emit("Time per chase frame relative to the default, measured in this run:")
    for label, value in rates.items():
        emit(f"- {label.strip()}: {base / value:.2f}x")
    emit()

    n_enc = QUICK_ENCODE_FRAMES if args.quick else ENCODE_FRAMES
    emit(f"## x264 encode, 640 x 480, CRF {DEFAULT_QUALITY.crf}, {n_enc} frames")
    emit()
    times = frame_times(0.0, float(phys.t[-1]), 30.0)
    picks = np.linspace(0, times.size - 1, n_enc).round().astype(int)
    with TrajectoryRenderer(phys, ghost=ghost, camera="chase", reuse=False) as r:
        # Consecutive frames (as in a video) from a few places in the run.
        starts = picks[:: n_enc // 10][:10]
        frames = [r.frame(float(times[min(s + k, times.size - 1)]))
                  for s in starts for k in range(n_enc // 10)]
    emit("| preset | frame/s | kbit/s at 30 frame/s |")
    emit("|---|---:|---:|")
    enc: dict[str, float] = {}
    for preset in (DEFAULT_QUALITY.preset,) if args.quick else PRESETS:
        fps_e, kbit = encode_rate(frames, preset, DEFAULT_QUALITY.crf)
        enc[preset] = fps_e
        mark = " (default)" if preset == DEFAULT_QUALITY.preset else ""
        emit(f"| {preset}{mark} | {fps_e:.0f} | {kbit:.0f} |")
    emit()

    times = frame_times(0.0, float(phys.t[-1]), 30.0)
    n = times.size
    with TrajectoryRenderer(phys, ghost=ghost, camera="chase") as r:
        n_drawn = int(r.drawn_mask(times).sum())
    r_fps, e_fps = base, enc[DEFAULT_QUALITY.preset]
    serial = n_drawn / r_fps + n / e_fps
    emit("## 100 s parking video, 30 frame/s, defaults")
    emit()
    emit(f"Projection for {n} frames: drawing all {n / r_fps:.0f} s; {n_drawn} of them show a"
         f" changed scene and are drawn ({n_drawn / r_fps:.0f} s), the others repeat the last"
         f" picture; encoding {n / e_fps:.0f} s; drawing + encoding one after the other"
         f" {serial:.0f} s (they overlap: the encoder is another process).")
    full = not (args.no_full or args.quick)
    if full and serial < FULL_VIDEO_LIMIT:
        emit(full_video(phys, ghost))
    elif full:
        emit(f"Full video skipped: projected {serial:.0f} s > {FULL_VIDEO_LIMIT:.0f} s.")
    emit()
    emit(f"Load average at the end: {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    if args.out:
        args.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
