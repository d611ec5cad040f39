"""Segmenter throughput against the issue's target: one hour of 20 hinges at 1 kHz in under 2 s on one core.

Run as ``python benches/bench_segment.py [--quick] [--json PATH]``.

- The demonstration comes from ``origami.demonstration.human_demonstration``: a random scenario of one to
  three hinges per step (10-90 deg, minimum-jerk moves of 0.3-1.5 s, pauses of 1-3 s), with tremor, sensor
  noise and overshoot at the expert preset's stated limits. One hour at 1 kHz is 3.6 million samples of 20
  hinges: 72 million float64 angles, 576 MB. The segmented steps are checked against the generated ones.
- ``origami.segment`` (one batch, GIL released, single-threaded by construction) is timed twice with
  ``origami.set_num_threads(1)``, each on the whole hour.
- ``Segmenter.push`` one sample per call from a Python loop, as a live reader calls it, on a slice.
- The comparison: a straightforward numpy implementation of the same state machine, a Python loop over the
  samples with numpy over the hinges (the stable window's start found by shrinking it while any hinge's
  ``np.ptp`` exceeds ``2 band``). It is sequential by nature, so it runs on a slice and is extrapolated to
  the hour, and its steps are checked against ours on that slice. It leaves out dropped readings (NaN), which
  the bench data does not have.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import pathlib
import platform
import sys
import time

import numpy as np

import origami
from origami.demonstration import human_demonstration, random_scenario

HINGES = 20
RATE_HZ = 1000.0
TARGET_S = 2.0
SEED = 20261212


def demonstration(seconds: float) -> tuple[np.ndarray, np.ndarray, list[tuple[int, ...]]]:
    """Exactly ``seconds`` of demonstration: times (T,), angles (T, H) and the hinges of every step that is
    complete (its pause included) before the end."""
    rng = np.random.default_rng(SEED)
    n_steps = int(seconds / 3.0)  # a step takes ~3.4 s on average: more than enough, cut below
    scenario = random_scenario(rng, HINGES, n_steps, min_move_deg=10.0)
    demo = human_demonstration(
        scenario, HINGES, rate_hz=RATE_HZ, seed=rng, move_s=(0.3, 1.5), pause_s=(1.0, 3.0), lead_s=1.0
    )
    n = int(seconds * RATE_HZ)
    if len(demo.t_s) < n:
        raise RuntimeError(f"the demonstration is {demo.t_s[-1]:.0f} s, shorter than {seconds:g} s")
    t_end = demo.t_s[n - 1]
    nexts = [d.t_move_s for d in demo.steps[1:]] + [np.inf]
    truth = [d.hinges for d, t_next in zip(demo.steps, nexts, strict=True) if t_next <= t_end]
    return demo.t_s[:n], demo.angles_rad[:n], truth


class NumpySegmenter:
    """The same state machine, sample by sample in Python, numpy across the hinges (no NaN handling)."""

    def __init__(self, n_hinges: int, trigger: float, band: float, settle: float) -> None:
        self.trigger, self.width, self.settle = trigger, 2.0 * band, settle
        self.phase = "start"
        self.hold = np.full(n_hinges, np.nan)
        self.set_point = np.full(n_hinges, np.nan)

    def run(self, times: np.ndarray, angles: np.ndarray) -> list[tuple[int, np.ndarray, np.ndarray]]:
        """(i_end, targets, moved) of every step."""
        steps = []
        start = 0
        t_prev = -math.inf
        for i in range(len(times)):
            t, row = times[i], angles[i]
            gap = t - t_prev > self.settle
            t_prev = t
            if self.phase == "stable":
                if (np.abs(row - self.hold) > self.trigger).any():
                    self.phase, start = "transient", i
                continue
            if gap:
                start = i
            while start < i and (np.ptp(angles[start : i + 1], axis=0) > self.width).any():
                start += 1
            if t - times[start] < self.settle:
                continue
            mean = angles[start : i + 1].mean(axis=0)
            self.hold = mean
            if self.phase == "start":
                self.set_point = mean
            else:
                moved = np.abs(mean - self.set_point) > self.trigger
                if moved.any():
                    steps.append((i, mean, moved))
                    self.set_point = mean
            self.phase = "stable"
        return steps


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        text = pathlib.Path("/proc/cpuinfo").read_text()
        for line in text.splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, Python {platform.python_version()}, numpy {np.__version__}, origami {origami.__version__}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help="2 minutes instead of an hour, for a smoke test")
    parser.add_argument("--json", type=pathlib.Path, help="also write the raw results here")
    args = parser.parse_args(argv)
    seconds = 120.0 if args.quick else 3600.0
    slice_s = 20.0 if args.quick else 60.0
    origami.set_num_threads(1)
    started = datetime.datetime.now(datetime.timezone.utc)

    t0 = time.perf_counter()
    times, angles, truth = demonstration(seconds)
    gen_s = time.perf_counter() - t0
    n = len(times)
    print(
        f"demonstration: {n:,} samples x {HINGES} hinges ({angles.nbytes / 1e6:.0f} MB), "
        f"{len(truth)} complete steps, generated in {gen_s:.1f} s"
    )

    runs = []
    for _ in range(2):
        t0 = time.perf_counter()
        steps = origami.segment(times, angles, preset="expert")
        runs.append(time.perf_counter() - t0)
    found = [tuple(s.moved_hinges) for s in steps]
    # The step cut by the end of the hour may or may not be found.
    exact = found[: len(truth)] == truth and len(found) - len(truth) in (0, 1)
    print(f"steps found: {len(steps)}; the {len(truth)} complete ones: {'all' if exact else 'NOT all'} exact")

    m = int(slice_s * RATE_HZ)
    seg = origami.Segmenter(HINGES)
    rows = list(angles[:m])
    t0 = time.perf_counter()
    for t, row in zip(times[:m].tolist(), rows, strict=True):
        seg.push(t, row)
    push_s = time.perf_counter() - t0

    p = origami.SEGMENT_PRESETS["expert"]
    t0 = time.perf_counter()
    ref = NumpySegmenter(HINGES, p["trigger"], p["band"], p["settle"]).run(times[:m], angles[:m])
    ref_s = time.perf_counter() - t0
    ours_slice = origami.segment(times[:m], angles[:m])
    agree = [i for i, _, _ in ref] == [s.i_end for s in ours_slice] and all(
        np.array_equal(mv, s.moved) and np.allclose(tg, s.targets, atol=1e-12, rtol=0)
        for (_, tg, mv), s in zip(ref, ours_slice, strict=True)
    )

    best = min(runs)
    rows_md = [
        "| method | samples | time | samples/s | one hour at 1 kHz |",
        "|---|---:|---:|---:|---:|",
    ]
    for k, r in enumerate(runs):
        rows_md.append(
            f"| `origami.segment`, batch, run {k + 1} | {n:,} | {r:.3f} s | {n / r:,.0f} "
            f"| {r * 3.6e6 / n:.2f} s |"
        )
    rows_md.append(
        f"| `Segmenter.push`, 1 sample per call from Python | {m:,} | {push_s:.3f} s | {m / push_s:,.0f} "
        f"| {push_s * 3.6e6 / m:.0f} s (extrapolated) |"
    )
    rows_md.append(
        f"| numpy state machine (Python loop) | {m:,} | {ref_s:.3f} s | {m / ref_s:,.0f} "
        f"| {ref_s * 3.6e6 / m:.0f} s (extrapolated) |"
    )
    print("\n".join(rows_md))
    print(f"\nnumpy reference agrees with ours on the {slice_s:g} s slice ({len(ref)} steps): {agree}")
    print(
        f"ours / numpy: {(n / best) / (m / ref_s):,.0f}x; {HINGES * n / best / 1e6:.0f} M angles/s; "
        f"{best * 1e9 / n:.1f} ns per sample, {best * 1e9 / n / HINGES:.2f} ns per angle"
    )
    hour = best * 3.6e6 / n
    print(
        f"target: one hour of {HINGES} hinges at 1 kHz in < {TARGET_S:g} s on one core: {hour:.2f} s "
        f"[{'met' if hour < TARGET_S else 'MISSED'}]"
    )
    print(f"run of {started:%Y-%m-%d %H:%M UTC} on {machine()}")
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "samples": n,
                    "hinges": HINGES,
                    "batch_s": runs,
                    "push_s": push_s,
                    "push_samples": m,
                    "numpy_s": ref_s,
                    "numpy_samples": m,
                    "numpy_agrees": agree,
                    "steps": len(steps),
                    "truth_steps": len(truth),
                    "exact": exact,
                },
                indent=1,
            )
        )
    return 0 if exact and agree else 1


if __name__ == "__main__":
    sys.exit(main())
