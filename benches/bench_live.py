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
            cal = sim.true_calibration().save(Path(tmp) / "cal.json")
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
