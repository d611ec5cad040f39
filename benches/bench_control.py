"""Control-loop latency and rate over a real pty: a sensor frame in to its PWM commands out.

Run as ``python benches/bench_control.py [--pattern tetra4] [--rate-hz 200 400] [--seconds 20]``. For each
stream rate, as a user would, it starts ``origami sim-robot`` in its own process and plays a hold program
(every actuated hinge to 90 deg, held) with the closed-loop controller over the pseudo-terminal, then prints,
from the controller's own timing of every frame (``RunResult.latency_s``: from the frame's arrival off the
wire to the write of its ``DUTY`` commands), the median and 99th percentile, and the frame rate the loop
sustained. A rate above the 200 Hz target shows the loop's headroom.
"""

from __future__ import annotations

import argparse
import datetime
import platform
import tempfile
from pathlib import Path

import numpy as np

import origami
from origami.calibration import CalibrationDB
from origami.controller import Controller
from origami.demo import start_sim_robot
from origami.program import Program, ProgramStep, hinge_checksum
from origami.reader import SerialReader


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--pattern", default="tetra4")
    parser.add_argument("--rate-hz", type=int, nargs="+", default=[200, 400])
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    print(f"date      {datetime.date.today()}  python {platform.python_version()}  {platform.machine()}")
    for rate in args.rate_hz:
        hold(args.pattern, rate, args.seconds)


def hold(pattern: str, rate_hz: int, seconds: float) -> None:
    pat = origami.load_pattern(pattern)
    targets: list[float | None] = [90.0 if k == "actuated" else None for k in pat.hinge_kind]
    step = ProgramStep(targets, [i for i, t in enumerate(targets) if t], 5.0, seconds, seconds + 30)
    prog = Program(pattern, pat.n_hinges, hinge_checksum(pat), [step])
    with tempfile.TemporaryDirectory() as tmp:
        proc, link, cal = start_sim_robot(pattern, Path(tmp))
        try:
            with SerialReader(link, reconnect=False) as reader:
                assert reader.wait_connected(5.0)
                reader.info()
                ctl = Controller(reader, pat, CalibrationDB.load(cal), "sim", rate_hz=rate_hz)
                result = ctl.run(prog)
                stats = reader.stats
        finally:
            proc.terminate()
            proc.wait(5)
    lat = result.latency_s * 1e3
    print(f"rate      asked {rate_hz} Hz: run {result.status}: {result.message}")
    sustained = result.frames / result.duration_s
    print(
        f"frames    {result.frames} in {result.duration_s:.2f} s: {sustained:.1f} Hz; "
        f"reader gaps {stats.gap}, bad lines {stats.bad_lines}"
    )
    print(
        f"latency   frame in to PWM out: median {np.median(lat):.3f} ms, "
        f"p99 {np.percentile(lat, 99):.3f} ms, "
        f"max {lat.max():.3f} ms"
    )


if __name__ == "__main__":
    main()
