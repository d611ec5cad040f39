"""End-to-end latency of interaction mode 1: simulated board -> pty -> reader -> filter, calibration,
consistent reconstruction -> meshcat, in one run.

Run as ``python benches/bench_live.py [--frames 600] [--motion w_shape]``. The simulated sheet streams at
30 Hz over a real pseudo-terminal; ``origami reconstruct`` shows it in a real meshcat server it starts.
It prints the frame rate held and the latency from a frame's arrival at the host to its view being sent.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import tempfile
from pathlib import Path

from origami import cli
from origami.calibration import CalibrationDB, ChannelCalibration
from origami.simdevice import SimulatedSheet


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=600)
    parser.add_argument("--motion", default="w_shape")
    args = parser.parse_args()
    print(
        f"date {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M UTC}; {platform.machine()}, "
        f"{os.cpu_count()} cores"
    )
    with tempfile.TemporaryDirectory() as tmp:
        sim = SimulatedSheet("sheet16", args.motion, seed=1, autostream_hz=30)
        try:
            db = CalibrationDB()
            for ch in (int(c) for c in sim.pattern.hinge_sensor if c >= 0):
                s = float(sim.model.sensitivity_ohm_per_rad[ch])
                db.set(
                    "sim",
                    ch,
                    ChannelCalibration(float(sim.model.r0_ohm[ch]), s, s, s, 0.0, 0.0, 0.0, (-3.0, 3.0), 0),
                )
            cal = db.save(Path(tmp) / "cal.json")
            cli.main(
                [
                    "reconstruct",
                    "--pattern",
                    "sheet16",
                    "--port",
                    sim.link_path,
                    "--calibration",
                    str(cal),
                    "--frames",
                    str(args.frames),
                    "--record",
                    str(Path(tmp) / "rec.jsonl"),
                ]
            )
        finally:
            sim.close()


if __name__ == "__main__":
    main()
