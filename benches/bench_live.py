"""End-to-end latency of interaction mode 1: simulated board -> pty -> reader -> filter, calibration,
consistent reconstruction -> meshcat, in one run.

Run as ``python benches/bench_live.py [--frames 600] [--motion w_shape]``. As a user would, it starts
``origami sim-device`` in its own process (the board streams at 30 Hz over a real pseudo-terminal) and
runs ``origami reconstruct`` against it, which shows the sheet in a real meshcat server it starts. It
prints the frame rate held and the latency from a frame's arrival off the wire to its view being sent.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from origami import cli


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
        link, cal = Path(tmp) / "board", Path(tmp) / "cal.json"
        board = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "origami",
                "sim-device",
                "--motion",
                args.motion,
                "--link",
                str(link),
                "--write-calibration",
                str(cal),
            ],
            stdout=subprocess.DEVNULL,
        )
        try:
            deadline = time.monotonic() + 30
            while not (link.exists() and cal.exists()):
                if time.monotonic() > deadline or board.poll() is not None:
                    raise SystemExit("the simulated board did not start")
                time.sleep(0.05)
            cli.main(
                [
                    "reconstruct",
                    "--pattern",
                    "sheet16",
                    "--port",
                    str(link),
                    "--calibration",
                    str(cal),
                    "--frames",
                    str(args.frames),
                    "--record",
                    str(Path(tmp) / "rec.jsonl"),
                ]
            )
        finally:
            board.terminate()
            board.wait(10)


if __name__ == "__main__":
    main()
