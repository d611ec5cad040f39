"""The ``origami`` command line: ``origami fold`` and ``origami info``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from origami._core import Kinematics, OrigamiError, Pattern
from origami.io import bundled_patterns, load_pattern, save_fold, write_obj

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


def _cmd_sim_device(args: argparse.Namespace) -> int:
    import time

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
        from origami.calibration import CalibrationDB

        db = CalibrationDB.load(args.write_calibration)
        for ch, cal in sim.true_calibration().devices["sim"].items():
            db.set("sim", ch, cal)
        print(f"wrote     {db.save(args.write_calibration)} (device 'sim', the sensors' true values)")
    try:
        print(f"port      {sim.port_path}")
        print(f"link      {sim.link_path}")
        print(f"motion    {sim.motion.name} ({sim.motion.duration_s:g} s, looping): {sim.motion.description}")
        rate = f"{sim.rate_hz} Hz from start" if sim.rate_hz else "after a STREAM command"
        print(f"stream    {rate}; Ctrl-C stops")
        sys.stdout.flush()
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        sim.close()
        s = sim.stats
        print(
            f"stats     {s.frames_sent} frames sent, {s.frames_dropped} dropped, {s.commands} commands OK, "
            f"{s.errors} ERR, {s.watchdog_trips} watchdog trip(s)"
        )
    return 0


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
