"""``origami run`` and ``origami demo``: a folding program played on a robot, real or simulated.

:func:`play` runs a :class:`origami.controller.Controller` on a port with a recording, an optional live
meshcat view and a progress display, and writes the Fig. 12/13-style plot. :func:`demo` starts the simulated
robot (``origami sim-robot``, in its own process, on a pseudo-terminal) and plays :func:`demo_program` on it:
for tetra4 the paper's two experiments of Fig. 12 (one hinge to 60 deg; all three to 110 deg, the
tetrahedron) and the five steps of Fig. 13; for dual_tetra the dual module of Fig. 14.
"""

from __future__ import annotations

import atexit
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from origami._core import Kinematics, OrigamiError, Pattern
from origami.calibration import CalibrationDB
from origami.controller import Controller, Gains, RunResult, SafetyLimits, gains_for, limits_dict
from origami.io import load_pattern
from origami.program import Program, ProgramStep, hinge_checksum

__all__ = ["demo", "demo_program", "play", "plot_run"]

FLAT_TOLERANCE_DEG = 8.0
"""Tolerance of the demo's return-to-flat steps: the spring alone brings a hinge back, and the gauge's
hysteresis (9 % of 90 deg) reads a hinge coming down a few degrees high."""


def _step(
    targets: list[float | None],
    moved: list[int],
    *,
    tol: float = 5.0,
    settle: float = 1.0,
    timeout: float = 25.0,
) -> ProgramStep:
    return ProgramStep(
        targets_deg=targets, moved=moved, tolerance_deg=tol, settle_s=settle, timeout_s=timeout
    )


def demo_program(pattern: Pattern, name: str) -> Program:
    """The built-in program for ``pattern``: tetra4's Fig. 12 and Fig. 13, or dual_tetra's Fig. 14.

    Steps whose source is ``"flat"`` return the robot flat between experiments (heaters off, springs
    return it) with a tolerance of :data:`FLAT_TOLERANCE_DEG`.
    """
    h = pattern.n_hinges
    actuated = [i for i in range(h) if pattern.hinge_kind[i] == "actuated"]
    flat: list[float | None] = [0.0 if i in actuated else None for i in range(h)]
    steps: list[ProgramStep] = []
    labels: list[str] = []
    if h == 3:
        a, b, c = 0, 1, 2
        tet = 109.5  # the closed tetrahedron, 180 - acos(1/3) deg, which the paper rounds to 110
        seq = [
            ([60.0, 0.0, 0.0], [a], "Fig. 12a: one hinge to 60 deg"),
            (flat, [a], "flat"),
            ([tet, tet, tet], [a, b, c], "Fig. 12b: all three to 110 deg, the tetrahedron"),
            (flat, [a, b, c], "flat"),
            ([None, None, 90.0], [c], "Fig. 13 step 1: hinge 3"),
            ([60.0, 60.0, 90.0], [a, b], "Fig. 13 step 2: hinges 1 and 2 together"),
            ([tet, 60.0, 90.0], [a], "Fig. 13 step 3: hinge 1"),
            ([tet, tet, 90.0], [b], "Fig. 13 step 4: hinge 2"),
            ([tet, tet, tet], [c], "Fig. 13 step 5: hinge 3"),
        ]
    elif len(actuated) == 6:
        m1, m2 = actuated[:3], actuated[3:]

        def pose(first: float, second: float) -> list[float | None]:
            return [first if i in m1 else second if i in m2 else None for i in range(h)]

        # The modules are joined by a spring hinge between their first flaps (hinges 0 and 3): folding
        # one of those alone lifts the other module by it. So each module folds its free flaps first, and
        # the two joined flaps rise together last, like a roof.
        free1, free2 = m1[1:], m2[1:]
        joined = [m1[0], m2[0]]

        def flaps(tiles: dict[int, float]) -> list[float | None]:
            return [tiles.get(i, 0.0) if i in actuated else None for i in range(h)]

        tet = 109.5
        seq = [
            (flaps({i: tet for i in free1}), free1, "Fig. 14: module 1 folds its free flaps"),
            (flaps({i: tet for i in free1 + free2}), free2, "Fig. 14: module 2 folds its free flaps"),
            (flaps({i: tet for i in actuated}), joined, "Fig. 14: the joined flaps close both tetrahedra"),
        ]
    else:
        seq = [
            ([45.0 if i in actuated else None for i in range(h)], actuated, "every actuated hinge to 45 deg")
        ]
    for targets, moved, label in seq:
        tol = FLAT_TOLERANCE_DEG if label == "flat" else 5.0
        steps.append(_step(list(targets), list(moved), tol=tol))
        labels.append(label)
    return Program(
        pattern_name=name,
        n_hinges=h,
        hinge_checksum=hinge_checksum(pattern),
        steps=steps,
        start_deg=[0.0] * h,
        source={"builtin": "origami demo", "labels": labels},
    )


def plot_run(
    recording_path: str | os.PathLike[str], path: str | os.PathLike[str], *, title: str | None = None
) -> Path:
    """Set points (dashed) and sensor readings (solid) against time, one colour per hinge, with each step
    shaded: the style of the paper's Fig. 12 and 13. Returns the image path."""
    from origami.plot import _figure_class, finish_angle_axes
    from origami.recording import read_recording

    rec = read_recording(recording_path)
    ok = np.array([c is not None and c.get("setpoint_rad") is not None for c in rec.control])
    t = rec.t_s[ok]
    ang = np.degrees(rec.angles_rad[ok])
    ctl = [c for c, k in zip(rec.control, ok, strict=True) if k]
    sp = np.degrees(
        np.array([[np.nan if v is None else v for v in c["setpoint_rad"]] for c in ctl], dtype=float)
    )
    steps = np.array([-1 if c["step"] is None else c["step"] for c in ctl])
    fig = _figure_class()(figsize=(10, 4.8), dpi=120, layout="constrained")
    ax = fig.add_subplot()
    for k in np.unique(steps[steps >= 0]):
        ts = t[steps == k]
        ax.axvspan(ts[0], ts[-1], color="#8ecae6" if k % 2 else "#f4a261", alpha=0.25, lw=0)
        ax.annotate(
            f"{k}",
            xy=(0.5 * (ts[0] + ts[-1]), 1.0),
            xycoords=("data", "axes fraction"),
            ha="center",
            va="bottom",
            fontsize=8,
        )
    for j in range(ang.shape[1]):
        if np.all(np.isnan(sp[:, j])) and np.all(np.isnan(ang[:, j])):
            continue
        c = f"C{j % 10}"
        ax.plot(t, ang[:, j], color=c, lw=0.9, label=f"sensor {j + 1}")
        ax.plot(t, sp[:, j], color=c, lw=1.4, ls="--")
    ax.plot([], [], color="0.3", ls="--", lw=1.4, label="set point")
    finish_angle_axes(fig, ax, title)
    out = Path(path)
    fig.savefig(out)
    return out


def _progress(stream: Any) -> Any:
    state = {"step": None, "last": 0.0}

    def on_frame(ctl: Controller, angles: np.ndarray) -> None:
        now = time.monotonic()
        if ctl.step_index == state["step"] and now - state["last"] < 1.0:
            return
        state["step"], state["last"] = ctl.step_index, now
        if ctl.step_index is None:
            return
        err = np.degrees(angles[ctl.hinges] - ctl.setpoint_rad)
        errs = " ".join(
            f"h{int(h)} {e:+6.1f}" for h, e in zip(ctl.hinges, err, strict=True) if not np.isnan(e)
        )
        duty = " ".join(f"{d:.2f}" for d in ctl.duty)
        stream.write(
            f"step {ctl.step_index:>2}  error (deg) {errs}  duty {duty}{'  PAUSED' if ctl.paused else ''}\n"
        )
        stream.flush()

    return on_frame


def play(
    program: Program,
    port: str,
    *,
    pattern: Pattern,
    pattern_name: str,
    calibration: CalibrationDB,
    device: str = "sim",
    out_dir: str | os.PathLike[str] = ".",
    stem: str = "run",
    viewer: bool = True,
    gains: list[Gains] | None = None,
    limits: SafetyLimits | None = None,
    rate_hz: int = 200,
    progress: Any = sys.stdout,
    zmq_url: str | None = None,
) -> tuple[RunResult, Path, Path | None]:
    """Plays ``program`` on the board at ``port`` and writes ``<stem>.jsonl`` (the recording) and
    ``<stem>.png`` (the plot) into ``out_dir``. Returns the result, the recording path and the plot path
    (None if matplotlib is missing)."""
    from origami.reader import SerialReader
    from origami.recording import Recorder

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rec_path = out / f"{stem}.jsonl"
    channels = sorted({int(c) for c in pattern.hinge_sensor if c >= 0})
    gains = gains if gains is not None else gains_for(pattern, program)
    limits = limits if limits is not None else SafetyLimits()
    recorder = Recorder(
        rec_path,
        pattern_name=pattern_name,
        channels=channels,
        n_hinges=pattern.n_hinges,
        overwrite=True,
        metadata={
            "program": program.to_dict(),
            "gains": [g.__dict__ for g in gains],
            "limits": limits_dict(limits),
            "port": port,
        },
    )
    reader = SerialReader(port, reconnect=False)
    view = None
    callbacks = [_progress(progress)] if progress is not None else []
    try:
        if not reader.wait_connected(5.0):
            raise OrigamiError(f"cannot open {port}")
        reader.write(b"\n")
        reader.version()
        reader.info()
        if viewer:
            from origami.viewer import SheetViewer

            view = SheetViewer(pattern, zmq_url=zmq_url)
            kin = Kinematics(pattern)
            if progress is not None:
                progress.write(f"view      {view.web_url}\n")
            shown = {"t": 0.0}

            def show(ctl: Controller, angles: np.ndarray) -> None:
                now = time.monotonic()
                if now - shown["t"] >= 1 / 30 and reader.pending() == 0:
                    shown["t"] = now
                    view.show(kin.fold(angles), hinge_values=angles)  # type: ignore[union-attr]

            callbacks.append(show)

        def on_frame(ctl: Controller, angles: np.ndarray) -> None:
            for cb in callbacks:
                cb(ctl, angles)

        ctl = Controller(
            reader,
            pattern,
            calibration,
            device,
            gains=gains,
            limits=limits,
            rate_hz=rate_hz,
            recorder=recorder,
            on_frame=on_frame,
        )
        previous = signal.getsignal(signal.SIGTERM)

        def on_term(signum: int, frame: Any) -> None:
            raise KeyboardInterrupt

        if threading_main():
            signal.signal(signal.SIGTERM, on_term)
        atexit.register(ctl.all_off)
        try:
            result = ctl.run(program)
        finally:
            atexit.unregister(ctl.all_off)
            if threading_main():
                signal.signal(signal.SIGTERM, previous)
    finally:
        recorder.close()
        reader.close()
        if view is not None:
            view.close()
    plot_path: Path | None = out / f"{stem}.png"
    try:
        plot_run(rec_path, plot_path, title=f"{pattern_name}: {result.status}")  # type: ignore[arg-type]
    except ImportError:
        plot_path = None
    return result, rec_path, plot_path


def threading_main() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def summary(result: RunResult, program: Program) -> str:
    """The run's table, its labels and its loop timing."""
    labels = program.source.get("labels") or []
    lines = [result.table()]
    if labels:
        lines.append("")
        lines.extend(f"  step {k}: {label}" for k, label in enumerate(labels))
    lat = result.latency_s
    if lat.size:
        lines.append(
            f"loop      {result.frames} frames in {result.duration_s:.1f} s "
            f"({result.frames / max(result.duration_s, 1e-9):.0f} Hz); "
            f"frame in to PWM out: median {np.median(lat) * 1e3:.2f} ms, "
            f"p99 {np.percentile(lat, 99) * 1e3:.2f} ms"
        )
    lines.append(f"result    {result.status}: {result.message}")
    return "\n".join(lines)


def start_sim_robot(
    pattern: str, workdir: Path, *, extra: list[str] | None = None
) -> tuple[subprocess.Popen[bytes], str, Path]:
    """Starts ``origami sim-robot`` in its own process; returns it, its link path and its calibration DB."""
    link = workdir / "robot"
    cal = workdir / "calibration.json"
    cmd = [
        sys.executable,
        "-m",
        "origami",
        "sim-robot",
        "--pattern",
        pattern,
        "--link",
        str(link),
        "--write-calibration",
        str(cal),
        "--quiet",
    ]
    proc = subprocess.Popen(cmd + (extra or []), stdin=subprocess.DEVNULL)
    deadline = time.monotonic() + 20.0
    while not (link.exists() and cal.exists()):
        if proc.poll() is not None:
            raise OrigamiError(f"the simulated robot exited with status {proc.returncode}")
        if time.monotonic() > deadline:
            proc.kill()
            raise OrigamiError("the simulated robot did not start within 20 s")
        time.sleep(0.05)
    return proc, str(link), cal


def demo(
    pattern: str = "tetra4",
    *,
    headless: bool = False,
    out_dir: str | os.PathLike[str] | None = None,
    progress: Any = sys.stdout,
    sim_args: list[str] | None = None,
    controller: dict[str, Any] | None = None,
    limits: SafetyLimits | None = None,
) -> tuple[RunResult, Program, Path]:
    """Starts the simulated robot, plays :func:`demo_program` on it and returns the result, the program
    and the output directory (recording ``demo.jsonl``, plot ``demo.png``). ``controller`` is a controller
    object (``{"gains": [...]}``, :func:`origami.controller.read_controller`) whose gains replace the
    defaults; ``limits`` replace the default safety limits; ``sim_args`` are extra ``origami sim-robot``
    options."""
    pat = load_pattern(pattern)
    name = Path(pattern).name.removesuffix(".fold")
    program = demo_program(pat, name)
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="origami-demo-"))
    with tempfile.TemporaryDirectory(prefix="origami-robot-") as tmp:
        proc, link, cal = start_sim_robot(pattern, Path(tmp), extra=sim_args)
        try:
            result, _, _ = play(
                program,
                link,
                pattern=pat,
                pattern_name=name,
                calibration=CalibrationDB.load(cal),
                out_dir=out,
                stem="demo",
                viewer=not headless,
                gains=gains_for(pat, program, controller=controller),
                limits=limits,
                progress=progress,
            )
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(5.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    return result, program, out
