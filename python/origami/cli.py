"""The ``origami`` command line: ``origami fold``, ``info``, sensing (``calibrate``, ``sim-device``,
``reconstruct``, ``export-recording``), teaching by demonstration (``segment``, ``program ...``) and
closed-loop control (``sim-robot``, ``run``, ``tune``, ``demo``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from origami._core import SEGMENT_PRESETS, Kinematics, OrigamiError, Pattern, Segmenter
from origami.io import bundled_patterns, load_pattern, save_fold, write_obj

if TYPE_CHECKING:
    from origami.calibration import CalibrationDB

__all__ = ["folded_fold", "main"]


def folded_fold(pat: Pattern, angles: np.ndarray, coords: np.ndarray) -> dict:
    """The pattern's FOLD dict with a ``foldedForm`` frame appended to ``file_frames``.

    Parameters
    ----------
    angles : (H,) float64, rad
    coords : (V, 3) float64, metres
    """
    fold = pat.to_fold()
    edge_deg: list[float | None] = [
        None if np.isnan(a) else float(np.degrees(a)) for a in pat.edges_fold_angle
    ]
    for edge, a in zip(pat.hinge_edges, angles, strict=True):
        edge_deg[int(edge)] = float(np.degrees(a))
    frame = {
        "frame_classes": ["foldedForm"],
        "frame_attributes": ["3D"],
        "frame_parent": pat.frame,
        "frame_inherit": True,
        "vertices_coords": (coords / pat.unit_scale_m).tolist(),
        "edges_foldAngle": edge_deg,
    }
    fold.setdefault("file_frames", []).append(frame)
    return fold


def _summary_lines(pat: Pattern, kin: Kinematics, name: str) -> list[str]:
    unit = f"{pat.unit!r}" + (" (no physical unit given: taken as metres)" if pat.unit_assumed else "")
    kinds = {k: pat.hinge_kind.count(k) for k in ("free", "spring", "actuated") if k in pat.hinge_kind}
    sensed = int((pat.hinge_sensor >= 0).sum())
    return [
        f"pattern   {name}",
        f"unit      {unit}",
        f"elements  {pat.n_vertices} vertices, {pat.n_edges} edges, {pat.n_faces} faces, "
        f"{pat.n_tiles} tiles, {pat.n_hinges} hinges",
        f"hinges    {', '.join(f'{n} {k}' for k, n in kinds.items()) or 'none'}; {sensed} sensed",
        f"tree      root tile {kin.root}, {len(kin.roots)} component(s), "
        f"{len(kin.loop_hinges)} loop hinge(s)",
    ]


def _cmd_info(args: argparse.Namespace) -> int:
    pat = load_pattern(args.pattern, frame=args.frame, strict=args.strict)
    if not pat.is_flat:
        print(f"pattern   {args.pattern} (not flat: a folded form)")
        print(f"elements  {pat.n_vertices} vertices, {pat.n_faces} faces, {pat.n_hinges} hinges")
        return 0
    kin = Kinematics(pat, root=args.root)
    print("\n".join(_summary_lines(pat, kin, args.pattern)))
    return 0


def _cmd_fold(args: argparse.Namespace) -> int:
    pat = load_pattern(args.pattern, frame=args.frame, strict=args.strict)
    kin = Kinematics(pat, root=args.root)
    if args.angles_deg is not None:
        angles = np.radians(np.array(args.angles_deg, dtype=np.float64))
        if angles.shape != (pat.n_hinges,):
            raise SystemExit(
                f"origami fold: --angles-deg has {angles.size} values, the pattern has {pat.n_hinges} hinges"
            )
    else:
        angles = pat.hinge_fold_angles * args.fraction
    coords = kin.fold(angles)
    residual = kin.closure_residual(angles)
    stem = Path(args.pattern).name.removesuffix(".fold")
    out = Path(args.out) if args.out else Path(f"{stem}_folded")
    out.parent.mkdir(parents=True, exist_ok=True)
    fold_path = save_fold(out.with_suffix(".fold"), folded_fold(pat, angles, coords))
    obj_path = write_obj(out.with_suffix(".obj"), coords, pat.faces, comment=f"origami fold {stem}, metres")
    lo, hi = coords.min(axis=0), coords.max(axis=0)
    lines = _summary_lines(pat, kin, args.pattern)
    deg = np.degrees(angles)
    lines.append(f"angles    {deg.min():+.2f} .. {deg.max():+.2f} deg over {pat.n_hinges} hinges")
    if residual.size:
        rot = np.degrees(np.linalg.norm(residual[:, :3], axis=1)).max()
        gap = np.linalg.norm(residual[:, 3:], axis=1).max() * 1e3
        lines.append(f"closure   worst loop hinge: {rot:.3g} deg, {gap:.3g} mm")
    lines.append("extent    " + " x ".join(f"{d * 1e3:.2f}" for d in hi - lo) + " mm")
    lines.append(f"wrote     {fold_path} (foldedForm frame), {obj_path}")
    print("\n".join(lines))
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from origami.calibration import CalibrationDB, fit_channel, read_sweep_csv

    sweep = read_sweep_csv(args.recording)
    db = CalibrationDB.load(args.db)
    print(f"device {args.device}: {len(sweep.resistance_ohm)} channel(s) from {args.recording}")
    print("channel   R0 (ohm)   sens. (mOhm/deg) [+ / -]   offset (mOhm)   residual (mOhm)   hysteresis")
    for ch, r in sweep.resistance_ohm.items():
        cal = fit_channel(sweep.angle_rad, r)
        db.set(args.device, ch, cal)
        per_deg = 1e3 * np.pi / 180.0
        print(
            f"ch{ch:<7} {cal.r0_ohm:10.4f}   {cal.sensitivity_ohm_per_rad * per_deg:6.3f} "
            f"[{cal.sensitivity_pos_ohm_per_rad * per_deg:.3f} / "
            f"{cal.sensitivity_neg_ohm_per_rad * per_deg:.3f}]   {cal.offset_ohm * 1e3:13.2f}   "
            f"{cal.residual_rms_ohm * 1e3:15.2f}   {cal.hysteresis_pct:8.1f} %"
        )
    print(f"wrote     {db.save(args.db)}")
    return 0


def _write_true_calibration(true: CalibrationDB, path: str) -> Path:
    """Merges a simulated board's true sensor calibration (device 'sim') into the database at `path`."""
    from origami.calibration import CalibrationDB

    db = CalibrationDB.load(path)
    for ch, cal in true.devices["sim"].items():
        db.set("sim", ch, cal)
    return db.save(path)


def _serve(board: Any, header: list[str], stats: Callable[[], str], *, quiet: bool = False) -> int:
    """Prints ``header``, serves a simulated board until Ctrl-C or SIGTERM, then closes it and prints
    ``stats()``."""
    import signal
    import time

    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        if not quiet:
            print("\n".join(header))
        sys.stdout.flush()
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        board.close()
        if not quiet:
            print(stats())
    return 0


def _cmd_sim_device(args: argparse.Namespace) -> int:
    from origami.simdevice import SimulatedSheet

    sim = SimulatedSheet(
        args.pattern,
        args.motion,
        seed=args.seed,
        link_path=args.link,
        max_rate_hz=args.max_rate_hz,
        autostream_hz=args.rate_hz,
    )
    if args.write_calibration:
        saved = _write_true_calibration(sim.true_calibration(), args.write_calibration)
        print(f"wrote     {saved} (device 'sim', the sensors' true values)")
    rate = f"{sim.rate_hz} Hz from start" if sim.rate_hz else "after a STREAM command"
    header = [
        f"port      {sim.port_path}",
        f"link      {sim.link_path}",
        f"motion    {sim.motion.name} ({sim.motion.duration_s:g} s, looping): {sim.motion.description}",
        f"stream    {rate}; Ctrl-C stops",
    ]

    def stats() -> str:
        s = sim.stats
        return (
            f"stats     {s.frames_sent} frames sent, {s.frames_dropped} dropped, {s.commands} commands OK, "
            f"{s.errors} ERR, {s.watchdog_trips} watchdog trip(s)"
        )

    return _serve(sim, header, stats)


def _cmd_sim_robot(args: argparse.Namespace) -> int:
    from origami.simrobot import SimulatedRobot

    robot = SimulatedRobot(
        args.pattern,
        seed=args.seed,
        link_path=args.link,
        supply_limit_w=args.supply_limit_w,
        supply_trip_s=args.supply_trip_s,
        physics_hz=args.physics_hz,
    )
    if args.write_calibration:
        _write_true_calibration(robot.true_calibration(), args.write_calibration)
    supply = "one per heater" if args.supply_limit_w == float("inf") else f"shared, {args.supply_limit_w:g} W"
    header = [
        f"port      {robot.port_path}",
        f"link      {robot.link_path}",
        f"robot     {args.pattern}: {robot.robot.actuated_hinges.size} SMA hinges, supply {supply}; "
        "Ctrl-C stops",
    ]

    def stats() -> str:
        s = robot.stats
        return (
            f"stats     {s.frames_sent} frames, {s.commands} commands OK, {s.errors} ERR, "
            f"{s.watchdog_trips} watchdog trip(s)"
        )

    return _serve(robot, header, stats, quiet=args.quiet)


def _limits(args: argparse.Namespace) -> Any:
    from origami.controller import SafetyLimits

    return SafetyLimits(max_duty=args.max_duty)


def _controller(args: argparse.Namespace) -> dict[str, Any] | None:
    """The controller object of ``--gains``, if given."""
    from origami.controller import read_controller

    return None if args.gains is None else read_controller(args.gains)


def _cmd_run(args: argparse.Namespace) -> int:
    from origami.calibration import CalibrationDB
    from origami.controller import gains_for
    from origami.demo import play, summary
    from origami.program import Program

    program = Program.load(args.program)
    pat, name = _pattern_for(args.pattern, program.pattern_name, "the program")
    result, rec, plot = play(
        program,
        args.port,
        pattern=pat,
        pattern_name=name,
        calibration=CalibrationDB.load(args.calibration),
        device=args.device,
        out_dir=args.out,
        stem=Path(args.program).stem,
        viewer=not args.headless,
        gains=gains_for(pat, program, controller=_controller(args)),
        limits=_limits(args),
        zmq_url=args.zmq_url,
    )
    print(summary(result, program))
    print(f"wrote     {rec}" + (f", {plot}" if plot else ""))
    return 0 if result.ok else 1


def _cmd_demo(args: argparse.Namespace) -> int:
    from origami.demo import demo, summary

    extra = [] if args.supply_limit_w is None else ["--supply-limit-w", str(args.supply_limit_w)]
    if args.supply_trip_s is not None:
        extra += ["--supply-trip-s", str(args.supply_trip_s)]
    result, program, out = demo(
        args.pattern,
        headless=args.headless,
        out_dir=args.out,
        sim_args=extra,
        controller=_controller(args),
        limits=_limits(args),
    )
    print(summary(result, program))
    print(f"wrote     {out / 'demo.jsonl'}, {out / 'demo.png'}")
    return 0 if result.ok else 1


def _cmd_tune(args: argparse.Namespace) -> int:
    import math

    from origami.calibration import CalibrationDB
    from origami.reader import SerialReader
    from origami.tune import relay_gains, relay_test, verify_gains

    pat = load_pattern(args.pattern)
    cal = CalibrationDB.load(args.calibration)
    at_deg = args.check_deg if args.at_deg is None else args.at_deg
    reader = SerialReader(args.port, reconnect=False)
    try:
        if not reader.wait_connected(5.0):
            raise OrigamiError(f"cannot open {args.port}")
        reader.info()
        resp = relay_test(
            reader,
            pat,
            cal,
            args.device,
            args.hinge,
            setpoint_rad=math.radians(at_deg),
            low_duty=args.low_duty,
            high_duty=args.high_duty,
            cycles=args.cycles,
        )
        g = relay_gains(resp.ultimate_gain, resp.period_s, max_duty=args.max_duty)
        print(
            f"relay     hinge {args.hinge} about {at_deg:g} deg, duty {args.low_duty:g}/{args.high_duty:g}: "
            f"{resp.cycles} cycles, amplitude {math.degrees(resp.amplitude_rad):.1f} deg, "
            f"period Pu {resp.period_s:.2f} s, Ku {resp.ultimate_gain:.3f} duty/rad"
        )
        print(
            f"gains     kp {g.kp:g}  ki {g.ki:g}  kd {g.kd:g}  "
            f"(Ziegler-Nichols PI: kp 0.45 Ku, Ti Pu/1.2; max_duty {g.max_duty:g})"
        )
        check = verify_gains(
            reader,
            pat,
            cal,
            args.device,
            args.hinge,
            g,
            target_deg=args.check_deg,
            tolerance_deg=args.check_tol_deg,
            cool_s=args.cool_s,
            name=Path(args.pattern).name.removesuffix(".fold"),
        )
        print(check.result.table())
        print(f"check     {'ok' if check.ok else 'FAILED'}: {check.summary()}")
        if not check.result.ok:
            print(f"          {check.result.status}: {check.result.message}")
        if args.write:
            from origami.controller import write_controller_gains

            write_controller_gains(args.write, pat.n_hinges, args.hinge, g)
            print(
                f'wrote     {args.write} (hinge {args.hinge} of a "controller" object: '
                "origami run/demo --gains)"
            )
    finally:
        reader.close()
    return 0 if check.ok else 1


def _cmd_reconstruct(args: argparse.Namespace) -> int:
    from origami.calibration import CalibrationDB
    from origami.live import SensorPipeline, run_live
    from origami.reader import SerialReader
    from origami.recording import Recorder
    from origami.viewer import SheetViewer

    pat = load_pattern(args.pattern)
    if not Path(args.calibration).is_file():
        raise OrigamiError(
            f"no calibration database {args.calibration}: fit one with 'origami calibrate SWEEP.csv --device "
            f"{args.device} --db {args.calibration}' (or, for the simulator, 'origami sim-device "
            f"--write-calibration {args.calibration}')"
        )
    pipeline = SensorPipeline(
        pat, CalibrationDB.load(args.calibration), args.device, window=args.window, consistent=not args.tree
    )
    recorder = (
        Recorder.for_pattern(
            args.record, pat, str(args.pattern), channels=[int(c) for c in pipeline.channels]
        )
        if args.record
        else None
    )
    reader = SerialReader(args.port)
    viewer = None
    try:
        if not reader.wait_connected(5.0):
            raise OrigamiError(f"cannot open {args.port}")
        info = reader.info()
        # The view first, then the stream, so no frame waits for the viewer to start.
        viewer = SheetViewer(pat, zmq_url=args.zmq_url, open_browser=args.open)
        reader.stream(30)
        print(f"board     {info}")
        print(f"view      {viewer.web_url}")
        sys.stdout.flush()
        try:
            done = run_live(reader, pipeline, viewer=viewer, recorder=recorder, frames=args.frames)
        except KeyboardInterrupt:
            done = None
    finally:
        if recorder is not None:
            recorder.close()
        reader.close()
    if viewer is not None:
        print(f"view      {viewer.format_stats()}")
        viewer.close()
    if done is not None:
        print(
            f"frames    {done['frames']} at {done['fps']:.1f} fps, {done['shown']} shown; arrival to view "
            f"{done['latency_mean_s'] * 1e3:.1f} ms mean, {done['latency_max_s'] * 1e3:.1f} ms max"
        )
    print(f"reader    {reader.stats.as_dict()}")
    return 0


def _cmd_export_recording(args: argparse.Namespace) -> int:
    from origami.recording import read_recording, to_fold_animation

    pat = load_pattern(args.pattern)
    rec = read_recording(args.recording)
    if rec.truncated:
        print(f"note      the last line ({rec.truncated_line}) was cut off and is skipped")
    path = save_fold(args.out, to_fold_animation(rec, pat, Kinematics(pat), nan=args.nan))
    print(f"wrote     {path}")
    return 0


def _pattern_for(name: str | None, fallback: str, what: str) -> tuple[Pattern, str]:
    """The pattern given on the command line, else the one a recording or program names."""
    chosen = name or fallback
    try:
        return load_pattern(chosen), chosen
    except FileNotFoundError as e:
        if name:
            raise
        raise OrigamiError(f"cannot load the pattern {what} names ({e}); pass --pattern") from None


def _segment_settings(args: argparse.Namespace) -> dict[str, Any]:
    given = {
        "trigger": None if args.trigger_deg is None else np.radians(args.trigger_deg),
        "band": None if args.band_deg is None else np.radians(args.band_deg),
        "settle": args.settle_s,
    }
    return {**given, "preset": args.preset}


def _cmd_segment(args: argparse.Namespace) -> int:
    from origami.program import Program
    from origami.recording import read_recording

    rec = read_recording(args.recording)
    if rec.truncated:
        print(f"note      the last line ({rec.truncated_line}) was cut off and is skipped")
    pat, pattern_name = _pattern_for(args.pattern, rec.pattern_name, f"the recording ({rec.pattern_name!r})")
    h = rec.angles_rad.shape[1]
    if h != pat.n_hinges:
        raise OrigamiError(f"the recording has {h} hinges, the pattern {pattern_name!r} has {pat.n_hinges}")
    settings = _segment_settings(args)
    seg = Segmenter(h, **settings)
    steps = seg.push_batch(rec.t_s, rec.angles_rad)
    duration = float(rec.t_s[-1] - rec.t_s[0]) if len(rec) else 0.0
    program = Program.from_steps(
        steps,
        pat,
        pattern_name=pattern_name,
        **settings,
        start_rad=seg.initial,
        tolerance_deg=args.tolerance_deg,
        timeout_s=args.timeout_s,
        source={"recording": str(args.recording), "samples": len(rec), "duration_s": round(duration, 3)},
    )
    program.validate(pat)
    print(f"recording {args.recording}: {len(rec)} samples over {duration:.2f} s, {h} hinges")
    if seg.phase != "stable":
        print(f"note      the recording ends in the {seg.phase} phase: its last motion is not a step")
    print(program.table())
    print(f"wrote     {program.save(args.out)}")
    if args.plot:
        from origami.plot import plot_segmentation

        plot_segmentation(
            rec.t_s,
            rec.angles_rad,
            steps,
            start=seg.initial,
            title=f"{args.recording}: {len(steps)} step(s), {seg!r}",
            path=args.plot,
        )
        print(f"wrote     {args.plot}")
    return 0


def _load_program(args: argparse.Namespace) -> Any:
    from origami.program import Program

    return Program.load(args.program)


def _check_against_pattern(args: argparse.Namespace, program: Any, *, required: bool) -> str:
    """Validates against --pattern, or the program's own pattern when it loads; says which."""
    if getattr(args, "pattern", None) is None and not required:
        try:
            pat = load_pattern(program.pattern_name)
        except (FileNotFoundError, OrigamiError):
            program.check()
            return f"checked (pattern {program.pattern_name!r} not found: limits not checked; pass --pattern)"
        program.validate(pat)
        return f"valid for {program.pattern_name!r}"
    pat, name = _pattern_for(args.pattern, program.pattern_name, "the program")
    program.validate(pat)
    return f"valid for {name!r}"


def _save_edit(args: argparse.Namespace, program: Any, what: str) -> int:
    status = _check_against_pattern(args, program, required=False)
    path = program.save(args.out or args.program)
    print(f"{what}; {len(program.steps)} step(s), {status}")
    print(f"wrote     {path}")
    return 0


def _cmd_program_show(args: argparse.Namespace) -> int:
    program = _load_program(args)
    print(program.table())
    return 0


def _cmd_program_validate(args: argparse.Namespace) -> int:
    program = _load_program(args)
    print(
        f"{args.program}: {len(program.steps)} step(s), "
        f"{_check_against_pattern(args, program, required=True)}"
    )
    return 0


def _targets(values: Sequence[str]) -> list[float | None]:
    out: list[float | None] = []
    for v in values:
        if v.lower() in ("null", "none", "-"):
            out.append(None)
            continue
        try:
            out.append(float(v))
        except ValueError:
            raise ValueError(f"--targets-deg: {v!r} is not a number or null") from None
    return out


def _cmd_program_insert(args: argparse.Namespace) -> int:
    program = _load_program(args)
    index = len(program.steps) if args.index == "end" else int(args.index)
    step = program.insert(
        index,
        _targets(args.targets_deg),
        tolerance_deg=args.tolerance_deg,
        settle_s=args.settle_s,
        timeout_s=args.timeout_s,
    )
    return _save_edit(args, program, f"inserted step {index} (moves hinge(s) {step.moved or 'none'})")


def _cmd_program_delete(args: argparse.Namespace) -> int:
    program = _load_program(args)
    program.delete(args.index)
    return _save_edit(args, program, f"deleted step {args.index}")


def _cmd_program_move(args: argparse.Namespace) -> int:
    program = _load_program(args)
    program.move(args.index, args.to)
    return _save_edit(args, program, f"moved step {args.index} to {args.to}")


def _cmd_program_retime(args: argparse.Namespace) -> int:
    program = _load_program(args)
    if args.settle_s is None and args.timeout_s is None and args.tolerance_deg is None:
        raise ValueError("nothing to change: give --settle-s, --timeout-s and/or --tolerance-deg")
    index = None if args.index == "all" else int(args.index)
    program.retime(index, settle_s=args.settle_s, timeout_s=args.timeout_s, tolerance_deg=args.tolerance_deg)
    return _save_edit(args, program, f"retimed {'every step' if index is None else f'step {index}'}")


def _cmd_program_export_fold(args: argparse.Namespace) -> int:
    program = _load_program(args)
    pat, name = _pattern_for(args.pattern, program.pattern_name, "the program")
    fold = program.to_fold_diagrams(pat)
    path = save_fold(args.out, fold)
    print(f"wrote     {path} (FOLD diagrams of {name!r}: {len(fold['file_frames'])} frame(s), one per step)")
    return 0


def _program_parser(sub: Any) -> None:
    prog = sub.add_parser(
        "program",
        help="show, edit, validate or export a folding program",
        description="Folding programs (docs/segmenter.md). Steps and hinges are numbered from 0. Editing "
        "commands rewrite the file (or write -o OUT) and validate the result against the pattern: --pattern, "
        "or the program's own pattern name when it loads.",
    )
    psub = prog.add_subparsers(dest="program_command", required=True)

    def program_arg(p: argparse.ArgumentParser, *, pattern_help: str | None = None, out: bool = True) -> None:
        p.add_argument("program", help="program file (JSON, origami-program)")
        p.add_argument(
            "--pattern", help=pattern_help or "pattern to validate against (default: the program's own)"
        )
        if out:
            p.add_argument("-o", "--out", help="write the result here instead of rewriting the program")

    def timing(p: argparse.ArgumentParser) -> None:
        p.add_argument("--tolerance-deg", type=float, help="reached when every hinge is within this, deg")
        p.add_argument("--settle-s", type=float, help="... for this long, s")
        p.add_argument("--timeout-s", type=float, help="the sequencer gives up on the step after this, s")

    show = psub.add_parser("show", help="print the steps as a table")
    show.add_argument("program")
    show.set_defaults(run=_cmd_program_show)

    val = psub.add_parser("validate", help="check a program against its pattern (hinges, checksum, limits)")
    program_arg(val, out=False)
    val.set_defaults(run=_cmd_program_validate)

    ins = psub.add_parser("insert", help="insert a step before step INDEX ('end' appends)")
    program_arg(ins)
    ins.add_argument("index", help="step index, or 'end'")
    ins.add_argument(
        "--targets-deg",
        nargs="+",
        required=True,
        help="one target per hinge, deg; 'null' keeps a hinge as it is",
    )
    timing(ins)
    ins.set_defaults(run=_cmd_program_insert)

    dele = psub.add_parser("delete", help="delete step INDEX")
    program_arg(dele)
    dele.add_argument("index", type=int)
    dele.set_defaults(run=_cmd_program_delete)

    mv = psub.add_parser("move", help="move step INDEX so that it becomes step TO")
    program_arg(mv)
    mv.add_argument("index", type=int)
    mv.add_argument("to", type=int)
    mv.set_defaults(run=_cmd_program_move)

    rt = psub.add_parser("retime", help="set the tolerance, settle time and/or timeout of step INDEX ('all')")
    program_arg(rt)
    rt.add_argument("index", help="step index, or 'all'")
    timing(rt)
    rt.set_defaults(run=_cmd_program_retime)

    ex = psub.add_parser(
        "export-fold", help="write the program as a FOLD 'diagrams' file, one frame per step"
    )
    program_arg(ex, pattern_help="the program's pattern (default: its own name)", out=False)
    ex.add_argument("-o", "--out", required=True, help="output .fold file")
    ex.set_defaults(run=_cmd_program_export_fold)


def _segment_parser(sub: Any) -> None:
    presets = ", ".join(
        f"{name} (trigger {np.degrees(p['trigger']):g} deg, band +-{np.degrees(p['band']):g} deg, "
        f"settle {p['settle']:g} s)"
        for name, p in SEGMENT_PRESETS.items()
    )
    seg = sub.add_parser(
        "segment",
        help="turn a recorded demonstration into a folding program",
        description="Segments a recording (origami-recording JSON Lines, from the sensors or the virtual "
        "environment) into folding steps and writes them as a folding program (docs/segmenter.md). "
        f"Presets: {presets}.",
    )
    seg.add_argument("recording", help="recording file (origami-recording JSON Lines)")
    seg.add_argument("-o", "--out", required=True, help="program file to write (JSON)")
    seg.add_argument("--pattern", help="the recorded pattern (default: the name in the recording's header)")
    seg.add_argument("--preset", choices=sorted(SEGMENT_PRESETS), default="expert", help="(default expert)")
    seg.add_argument("--trigger-deg", type=float, help="trigger angle, deg (overrides the preset)")
    seg.add_argument("--band-deg", type=float, help="error band half-width, deg (overrides the preset)")
    seg.add_argument("--settle-s", type=float, help="settling time, s (overrides the preset)")
    seg.add_argument("--tolerance-deg", type=float, help="each step's tolerance, deg (default: the band)")
    seg.add_argument("--timeout-s", type=float, default=30.0, help="each step's timeout, s (default 30)")
    seg.add_argument("--plot", metavar="PNG", help="also draw the segmentation (paper Fig. 13 style)")
    seg.set_defaults(run=_cmd_segment)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="origami", description="Robotic origami toolkit.")
    sub = parser.add_subparsers(dest="command", required=True)
    names = ", ".join(bundled_patterns())

    def common(p: argparse.ArgumentParser) -> None:
        p.add_argument("pattern", help=f"a .fold file or a bundled pattern ({names})")
        p.add_argument("--frame", type=int, default=0, help="FOLD frame to read (default 0)")
        p.add_argument("--root", type=int, default=0, help="reference tile (default 0)")
        p.add_argument("--strict", action="store_true", help="fold-angle sign contradictions are errors")

    info = sub.add_parser("info", help="summarise a pattern")
    common(info)
    info.set_defaults(run=_cmd_info)

    fold = sub.add_parser("fold", help="fold a pattern and write its folded form (FOLD + OBJ)")
    common(fold)
    fold.add_argument("--angles-deg", type=float, nargs="+", help="one fold angle per hinge, degrees")
    fold.add_argument(
        "--fraction",
        type=float,
        default=1.0,
        help="fold to this fraction of the file's edges_foldAngle (default 1)",
    )
    fold.add_argument("-o", "--out", help="output path without suffix (default <pattern>_folded)")
    fold.set_defaults(run=_cmd_fold)

    cal = sub.add_parser("calibrate", help="fit bend-sensor calibrations from a sweep recording")
    cal.add_argument("recording", help="CSV with t_s, angle_rad (reference encoder) and ch<N> columns (ohm)")
    cal.add_argument("--device", required=True, help="device name the calibrations are stored under")
    cal.add_argument("--db", default="calibration.json", help="calibration database (created or updated)")
    cal.set_defaults(run=_cmd_calibrate)

    sim = sub.add_parser("sim-device", help="serve a simulated board with a sheet on a pseudo-terminal")
    sim.add_argument("--pattern", default="sheet16", help="pattern of the simulated sheet (default sheet16)")
    sim.add_argument("--motion", default="corner_fold", help="scripted motion (see origami.motions.MOTIONS)")
    sim.add_argument(
        "--rate-hz",
        type=int,
        default=30,
        help="stream at once at this rate, Hz; 0 waits for STREAM (default 30)",
    )
    sim.add_argument("--max-rate-hz", type=int, default=46, help="highest STREAM rate accepted (default 46)")
    sim.add_argument("--seed", type=int, default=0, help="seed of the sensor model (default 0)")
    sim.add_argument("--link", help="stable symlink to the pty (default: a temporary directory)")
    sim.add_argument(
        "--write-calibration",
        metavar="DB",
        help="also store the simulated sensors' true calibration in this database (device 'sim')",
    )
    sim.set_defaults(run=_cmd_sim_device)

    live = sub.add_parser("reconstruct", help="show a sensing sheet's shape live from its board")
    live.add_argument("--pattern", required=True, help="the sheet's pattern (file or bundled name)")
    live.add_argument("--port", required=True, help="serial port (path or pyserial URL)")
    live.add_argument(
        "--calibration", required=True, metavar="DB", help="calibration database (origami calibrate)"
    )
    live.add_argument("--device", default="sim", help="device name in the database (default sim)")
    live.add_argument("--window", type=int, default=20, help="moving-average window, frames (default 20)")
    live.add_argument("--tree", action="store_true", help="plain BFS tree, as the paper (no reconciliation)")
    live.add_argument("--record", metavar="FILE", help="append every frame to this recording as it arrives")
    live.add_argument("--frames", type=int, help="stop after this many frames (default: until Ctrl-C)")
    live.add_argument("--zmq-url", help="use a running meshcat server instead of starting one")
    live.add_argument("--open", action="store_true", help="open the view in a browser")
    live.set_defaults(run=_cmd_reconstruct)

    export = sub.add_parser("export-recording", help="write a recording as a multi-frame FOLD animation")
    export.add_argument("recording")
    export.add_argument("--pattern", required=True)
    export.add_argument("-o", "--out", required=True, help="output .fold file")
    export.add_argument("--nan", choices=["error", "previous", "zero"], default="error")
    export.set_defaults(run=_cmd_export_recording)

    robot = sub.add_parser(
        "sim-robot", help="serve a simulated SMA robot (physics, actuators, sensors) on a pty"
    )
    robot.add_argument("--pattern", default="tetra4", help="pattern of the robot (default tetra4)")
    robot.add_argument("--link", help="stable symlink to the pty (default: a temporary directory)")
    robot.add_argument("--seed", type=int, default=0, help="seed of the sensor noise and fabrication spread")
    robot.add_argument(
        "--physics-hz", type=float, default=200.0, help="physics frames per second (default 200)"
    )
    robot.add_argument(
        "--supply-limit-w",
        type=float,
        default=float("inf"),
        help="every heater on one supply of this many watts (default: one supply per heater)",
    )
    robot.add_argument(
        "--supply-trip-s",
        type=float,
        default=float("inf"),
        help="an overload this long trips the shared supply for 0.3 s (default: it only sags)",
    )
    robot.add_argument(
        "--write-calibration", metavar="DB", help="store the sensors' true calibration (device 'sim')"
    )
    robot.add_argument("--quiet", action="store_true", help="print nothing")
    robot.set_defaults(run=_cmd_sim_robot)

    def control_options(p: argparse.ArgumentParser) -> None:
        p.add_argument("--headless", action="store_true", help="no live meshcat view")
        p.add_argument("--out", default=".", help="directory for the recording and the plot (default .)")
        p.add_argument(
            "--max-duty", type=float, default=0.6, help="safety limit on every heater's duty (default 0.6)"
        )
        p.add_argument("--zmq-url", help="use a running meshcat server instead of starting one")
        p.add_argument("--gains", metavar="FILE", help="PID gains per hinge (origami tune --write)")

    run = sub.add_parser(
        "run", help="play a folding program on a robot (closed loop), recording and plotting it"
    )
    run.add_argument("program", help="program JSON (origami segment / origami program)")
    run.add_argument("--port", required=True, help="serial port (path or pyserial URL)")
    run.add_argument("--calibration", required=True, metavar="DB", help="calibration database")
    run.add_argument("--device", default="sim", help="device name in the database (default sim)")
    run.add_argument("--pattern", help="the robot's pattern (default: the one the program names)")
    control_options(run)
    run.set_defaults(run=_cmd_run)

    dem = sub.add_parser("demo", help="the paper's closed-loop experiments on the simulated robot")
    dem.add_argument("--pattern", default="tetra4", help="tetra4 (Fig. 12, 13) or dual_tetra (Fig. 14)")
    dem.add_argument("--headless", action="store_true", help="no live meshcat view (scripts and CI)")
    dem.add_argument("--out", help="directory for demo.jsonl and demo.png (default: a new temporary one)")
    dem.add_argument("--supply-limit-w", type=float, help="share one heater supply of this many watts")
    dem.add_argument(
        "--supply-trip-s", type=float, help="an overload this long trips the shared supply (default: never)"
    )
    dem.add_argument("--gains", metavar="FILE", help="PID gains per hinge (origami tune --write)")
    dem.add_argument(
        "--max-duty",
        type=float,
        default=0.6,
        help="safety limit on every heater's duty (default 0.6; on a shared supply, at most its watts "
        "over the heaters' total)",
    )
    dem.set_defaults(run=_cmd_demo)

    tune = sub.add_parser("tune", help="relay-test a hinge on the device, propose PID gains and check them")
    tune.add_argument("--port", required=True)
    tune.add_argument("--pattern", required=True)
    tune.add_argument("--calibration", required=True, metavar="DB")
    tune.add_argument("--device", default="sim")
    tune.add_argument("--hinge", type=int, default=0)
    tune.add_argument(
        "--at-deg", type=float, help="set point of the relay test (default: the check's target)"
    )
    tune.add_argument("--low-duty", type=float, default=0.05, help="relay's low duty (default 0.05)")
    tune.add_argument("--high-duty", type=float, default=0.35, help="relay's high duty (default 0.35)")
    tune.add_argument("--cycles", type=int, default=4, help="relay periods analysed (default 4)")
    tune.add_argument(
        "--cool-s", type=float, default=5.0, help="wait before the closed-loop check (default 5 s)"
    )
    tune.add_argument(
        "--check-deg", type=float, default=60.0, help="target of the closed-loop check (default 60)"
    )
    tune.add_argument(
        "--check-tol-deg", type=float, default=3.0, help="tolerance of the closed-loop check (default 3)"
    )
    tune.add_argument("--max-duty", type=float, default=0.6)
    tune.add_argument(
        "--write",
        metavar="FILE",
        help="store the hinge's gains in this controller object (other hinges' entries are kept)",
    )
    tune.set_defaults(run=_cmd_tune)

    _segment_parser(sub)
    _program_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return int(args.run(args))
    except (OrigamiError, FileNotFoundError, ValueError) as e:
        print(f"origami {args.command}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
