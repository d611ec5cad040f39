"""The streaming filters on the paper's noise figures, and their throughput against plain numpy.

Run as ``python benches/bench_filter.py [--quick] [--json PATH] [--update-docs]``. With ``--update-docs`` the
results (with date, machine and commit) replace the generated section of ``docs/filtering.md``.

- Noise: one hour at 100 Hz of unfolded sensors, R0 plus white Gaussian noise of 12 mOhm standard
  deviation (paper section 4.2), through each filter. Reported in mOhm and in degrees at the paper's
  6 mOhm/deg: the standard deviation, the peak to peak of 10 s records (the median over all of them: the
  paper's raw 75 mOhm is a record of about that length) and the peak to peak over the whole hour (the
  worst channel), with the noise reduction theory predicts.
- Throughput, for 20 channels (the sensing sheet) and 1,000: ours one frame per call (``process(frame,
  out=...)`` from a Python loop, as a live reader calls it) and one (T, C) batch per call, against a
  straightforward numpy implementation of the same filter (no scipy): a ring buffer updated per frame,
  and for batches the vectorised form (cumulative sums for the moving average, ``np.median`` over
  sliding windows for the median; the one-pole is sequential, so its numpy batch is a loop over frames).
  Each numpy implementation is checked against ours before it is timed. Times are medians of several
  repetitions of ``time.perf_counter_ns``, after a warm-up.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import pathlib
import platform
import re
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import origami

SEED = 20240611
RATE_HZ = 100.0
NOISE_STD_OHM = 0.012
SENSITIVITY_OHM_PER_DEG = 0.006
RECORD_FRAMES = 1000  # 10 s at 100 Hz
SETTLE_FRAMES = 1000
ATOL_OHM = 1e-9
DOC = pathlib.Path(__file__).resolve().parents[1] / "docs" / "filtering.md"
BEGIN, END = "<!-- bench_filter:begin -->", "<!-- bench_filter:end -->"


def one_pole_cutoff_hz(alpha: float) -> float:
    """The cutoff that gives `alpha` at RATE_HZ: alpha = 1 - exp(-2 pi fc / fs)."""
    return -math.log1p(-alpha) * RATE_HZ / (2.0 * math.pi)


ALPHA_20 = 2.0 / 21.0  # the moving average of 20's delay and noise gain


# ----------------------------------------------------------------------------------------------------------
# Timing
# ----------------------------------------------------------------------------------------------------------


def measure(fn: Callable[[], object], *, reps: int, min_rep_s: float) -> float:
    """Median wall time of one call of `fn`, in ns: warm up, pick a call count per repetition, repeat."""
    fn()
    t0 = time.perf_counter_ns()
    fn()
    one = max(time.perf_counter_ns() - t0, 1)
    number = max(1, math.ceil(min_rep_s * 1e9 / one))
    samples = []
    for _ in range(reps):
        t0 = time.perf_counter_ns()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter_ns() - t0) / number)
    return statistics.median(samples)


# ----------------------------------------------------------------------------------------------------------
# numpy references
# ----------------------------------------------------------------------------------------------------------


class NumpyMovingAverage:
    """A (W, C) ring buffer and a running sum, updated with numpy once per frame."""

    def __init__(self, channels: int, window: int) -> None:
        self.window = window
        self.ring = np.zeros((window, channels))
        self.sum = np.zeros(channels)
        self.pos = 0
        self.seen = 0

    def process(self, frame: np.ndarray) -> np.ndarray:
        self.sum += frame - self.ring[self.pos]
        self.ring[self.pos] = frame
        self.pos = (self.pos + 1) % self.window
        self.seen = min(self.seen + 1, self.window)
        return self.sum / self.seen

    def batch(self, x: np.ndarray) -> np.ndarray:
        """A whole (T, C) stream from a fresh state, by cumulative sums."""
        c = np.cumsum(x, axis=0)
        out = c.copy()
        out[self.window :] -= c[: -self.window]
        out /= np.minimum(np.arange(1, len(x) + 1), self.window)[:, None]
        return out


class NumpyOnePole:
    """``y += alpha (x - y)`` with numpy over the channels, once per frame."""

    def __init__(self, channels: int, alpha: float) -> None:
        self.alpha = alpha
        self.y = np.zeros(channels)
        self.started = False

    def process(self, frame: np.ndarray) -> np.ndarray:
        if self.started:
            self.y += self.alpha * (frame - self.y)
        else:
            self.y[:] = frame
            self.started = True
        return self.y.copy()

    def batch(self, x: np.ndarray) -> np.ndarray:
        """Sequential by nature: a loop over frames."""
        out = np.empty_like(x)
        for t, frame in enumerate(x):
            out[t] = self.process(frame)
        return out


class NumpyMedian:
    """A (W, C) ring buffer and ``np.median`` over it, once per frame."""

    def __init__(self, channels: int, window: int) -> None:
        self.window = window
        self.ring = np.zeros((window, channels))
        self.pos = 0
        self.seen = 0

    def process(self, frame: np.ndarray) -> np.ndarray:
        self.ring[self.pos] = frame
        self.pos = (self.pos + 1) % self.window
        self.seen = min(self.seen + 1, self.window)
        return np.median(self.ring[: self.seen], axis=0)

    def batch(self, x: np.ndarray, chunk: int = 256) -> np.ndarray:
        """A whole (T, C) stream from a fresh state: ``np.median`` over sliding windows, in chunks."""
        w = self.window
        out = np.empty_like(x)
        for t in range(min(w - 1, len(x))):
            out[t] = np.median(x[: t + 1], axis=0)
        for start in range(w - 1, len(x), chunk):
            stop = min(start + chunk, len(x))
            views = np.lib.stride_tricks.sliding_window_view(x[start - w + 1 : stop], w, axis=0)
            out[start:stop] = np.median(views, axis=-1)
        return out


# ----------------------------------------------------------------------------------------------------------
# Noise on the paper's figures
# ----------------------------------------------------------------------------------------------------------


Chain = Callable[[], list[Any]]


def noise_filters(channels: int) -> list[tuple[str, Chain, float]]:
    """(name, a function building a fresh chain of filters, the std reduction theory predicts)."""
    ma = origami.MovingAverage
    med = origami.Median
    fc_hz = one_pole_cutoff_hz(ALPHA_20)
    return [
        ("raw", list, 1.0),
        ("moving average, W = 10", lambda: [ma(channels, 10)], math.sqrt(10)),
        ("moving average, W = 20", lambda: [ma(channels, 20)], math.sqrt(20)),
        (
            f"one-pole, fc = {fc_hz:.2f} Hz (alpha = 2/21)",
            lambda: [origami.OnePole(channels, fc_hz, RATE_HZ)],
            math.sqrt((2 - ALPHA_20) / ALPHA_20),
        ),
        # The median of W Gaussian samples: variance ~ pi sigma^2 / (2 W), a little less for small W.
        ("median, W = 5", lambda: [med(channels, 5)], math.sqrt(2 * 5 / math.pi)),
        ("median, W = 21", lambda: [med(channels, 21)], math.sqrt(2 * 21 / math.pi)),
        ("median W = 5, then moving average W = 20", lambda: [med(channels, 5), ma(channels, 20)], math.nan),
    ]


def noise_table(hours: float, channels: int) -> list[dict[str, Any]]:
    rng = np.random.default_rng(SEED)
    frames = int(hours * 3600 * RATE_HZ)
    r0_ohm = rng.uniform(100.0, 400.0, channels)
    x = r0_ohm + rng.normal(0.0, NOISE_STD_OHM, (frames, channels))
    rows = []
    for name, make_chain, theory in noise_filters(channels):
        chain = make_chain()
        y = x
        for f in chain:
            y = f.process(y)
        delay = sum(f.delay_samples for f in chain)
        dev = y[SETTLE_FRAMES:] - r0_ohm
        std = float(dev.std(axis=0).mean())
        n_rec = len(dev) // RECORD_FRAMES
        rec = dev[: n_rec * RECORD_FRAMES].reshape(n_rec, RECORD_FRAMES, channels)
        p2p_rec = float(np.median(rec.max(axis=1) - rec.min(axis=1)))
        p2p_all = float((dev.max(axis=0) - dev.min(axis=0)).max())
        rows.append(
            {
                "filter": name,
                "delay_samples": delay,
                "delay_ms": 1e3 * delay / RATE_HZ,
                "std_ohm": std,
                "p2p_10s_ohm": p2p_rec,
                "p2p_run_ohm": p2p_all,
                "reduction": NOISE_STD_OHM / std,
                "reduction_theory": theory,
            }
        )
    return rows


def noise_markdown(rows: list[dict[str, Any]], hours: float, channels: int) -> str:
    deg = 1.0 / SENSITIVITY_OHM_PER_DEG
    lines = [
        f"{hours:g} h at {RATE_HZ:g} Hz, {channels} channels (seed {SEED}); the first {SETTLE_FRAMES} frames "
        "are dropped as start-up. Degrees at 6 mOhm/deg.",
        "",
        f"| filter | delay | std, mOhm | std, deg | p2p 10 s, mOhm | p2p 10 s, deg | p2p {hours:g} h, mOhm "
        f"| p2p {hours:g} h, deg | std reduction (theory) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        theory = "" if math.isnan(r["reduction_theory"]) else f" ({r['reduction_theory']:.2f})"
        lines.append(
            f"| {r['filter']} | {r['delay_samples']:.1f} samples, {r['delay_ms']:.0f} ms "
            f"| {1e3 * r['std_ohm']:.2f} | {deg * r['std_ohm']:.2f} "
            f"| {1e3 * r['p2p_10s_ohm']:.1f} | {deg * r['p2p_10s_ohm']:.2f} "
            f"| {1e3 * r['p2p_run_ohm']:.1f} | {deg * r['p2p_run_ohm']:.2f} "
            f"| {r['reduction']:.2f}x{theory} |"
        )
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------------------
# Throughput
# ----------------------------------------------------------------------------------------------------------


def throughput(channels: int, batch_frames: int, loop_frames: int, reps: int, min_rep_s: float) -> list[dict]:
    rng = np.random.default_rng(SEED)
    x = 350.0 + rng.normal(0.0, NOISE_STD_OHM, (batch_frames, channels))
    loop_x = x[:loop_frames]
    specs: list[tuple[str, Callable[[], Any], Callable[[], Any]]] = [
        (
            "moving average W = 20",
            lambda: origami.MovingAverage(channels, 20),
            lambda: NumpyMovingAverage(channels, 20),
        ),
        (
            "one-pole alpha = 2/21",
            lambda: origami.OnePole(channels, one_pole_cutoff_hz(ALPHA_20), RATE_HZ),
            lambda: NumpyOnePole(channels, ALPHA_20),
        ),
        ("median W = 21", lambda: origami.Median(channels, 21), lambda: NumpyMedian(channels, 21)),
    ]
    rows = []
    for name, ours_make, ref_make in specs:
        # Check the references against ours before timing them.
        check = min(batch_frames, 3000)
        want = ours_make().process(x[:check])
        ref = ref_make()
        per_frame = np.array([ref.process(f) for f in x[:check]])
        diff_frames = float(np.abs(per_frame - want).max())
        diff_batch = float(np.abs(ref_make().batch(x[:check]) - want).max())
        assert diff_frames < ATOL_OHM and diff_batch < ATOL_OHM, (name, diff_frames, diff_batch)

        ours, out_frame, out_batch = ours_make(), np.empty(channels), np.empty_like(x)
        ref = ref_make()

        def ours_loop(f: Any = ours, o: np.ndarray = out_frame) -> None:
            for frame in loop_x:
                f.process(frame, out=o)

        def ref_loop(f: Any = ref) -> None:
            for frame in loop_x:
                f.process(frame)

        def ours_batch(f: Any = ours, o: np.ndarray = out_batch) -> None:
            f.process(x, out=o)

        def ref_batch(make: Callable[[], Any] = ref_make) -> None:
            make().batch(x)

        times = {
            "ours_frame": measure(ours_loop, reps=reps, min_rep_s=min_rep_s) / loop_frames,
            "numpy_frame": measure(ref_loop, reps=reps, min_rep_s=min_rep_s) / loop_frames,
            "ours_batch": measure(ours_batch, reps=reps, min_rep_s=min_rep_s) / batch_frames,
            "numpy_batch": measure(ref_batch, reps=reps, min_rep_s=min_rep_s) / batch_frames,
        }
        rows.append(
            {
                "filter": name,
                "channels": channels,
                "batch_frames": batch_frames,
                "ns_per_frame": times,
                "frames_per_s": {k: 1e9 / v for k, v in times.items()},
                "check_max_abs_diff_ohm": max(diff_frames, diff_batch),
            }
        )
    return rows


def throughput_markdown(rows: list[dict]) -> str:
    lines = [
        "| channels | filter | ours, 1 frame per call | numpy, 1 frame per call | ratio "
        "| ours, batch | numpy, batch | ratio | ours batch, ns per sample |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        f = r["frames_per_s"]
        ns = r["ns_per_frame"]["ours_batch"] / r["channels"]
        lines.append(
            f"| {r['channels']} | {r['filter']} | {f['ours_frame']:,.0f} | {f['numpy_frame']:,.0f} "
            f"| {f['ours_frame'] / f['numpy_frame']:.1f}x "
            f"| {f['ours_batch']:,.0f} | {f['numpy_batch']:,.0f} | {f['ours_batch'] / f['numpy_batch']:.1f}x "
            f"| {ns:.2f} |"
        )
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------------------
# Report
# ----------------------------------------------------------------------------------------------------------


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        text = pathlib.Path("/proc/cpuinfo").read_text()
        found = re.search(r"model name\s*:\s*(.+)", text)
        cpu = found.group(1).strip() if found else cpu
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}, origami {origami.__version__}"
    )


def git_head() -> str:
    root = pathlib.Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return f"{head}{' + uncommitted changes' if dirty else ''}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--quick", action="store_true", help="short runs, for a smoke test")
    parser.add_argument("--json", type=pathlib.Path, help="also write the raw results here")
    parser.add_argument("--update-docs", action="store_true", help="rewrite the results in docs/filtering.md")
    args = parser.parse_args(argv)

    hours = 0.05 if args.quick else 1.0
    noise_channels = 4
    reps, min_rep_s = (2, 0.05) if args.quick else (5, 0.3)
    started = datetime.datetime.now(datetime.timezone.utc)

    rows = noise_table(hours, noise_channels)
    noise_md = noise_markdown(rows, hours, noise_channels)
    print(noise_md, end="\n\n")

    tp = []
    for channels, batch_frames, loop_frames in [(20, 100_000, 5_000), (1000, 10_000, 1_000)]:
        if args.quick:
            batch_frames, loop_frames = batch_frames // 20, loop_frames // 10
        tp += throughput(channels, batch_frames, loop_frames, reps, min_rep_s)
    tp_md = throughput_markdown(tp)
    print(tp_md, end="\n\n")
    ratios = []
    for r in tp:
        ns = r["ns_per_frame"]
        ratios.append(
            f"{r['channels']} ch {r['filter']}: per frame {ns['numpy_frame'] / ns['ours_frame']:.1f}x, "
            f"batch {ns['numpy_batch'] / ns['ours_batch']:.1f}x"
        )
    print("Ratios (numpy time / ours, > 1 means ours is faster):\n- " + "\n- ".join(ratios))

    stamp = started.strftime("%Y-%m-%d %H:%M UTC")
    header = (
        f"Run of {stamp} (HEAD {git_head()}) on {machine()}, with "
        f"`python benches/bench_filter.py{' --quick' if args.quick else ''} --update-docs`."
    )
    if args.json:
        args.json.write_text(
            json.dumps({"when": stamp, "machine": machine(), "noise": rows, "throughput": tp}, indent=1)
        )
    if args.update_docs:
        text = DOC.read_text(encoding="utf-8")
        if BEGIN not in text or END not in text:
            print(f"{DOC} has no {BEGIN} ... {END} section to update", file=sys.stderr)
            return 1
        body = (
            f"{BEGIN}\n{header}\n\n### Noise left after each filter\n\n{noise_md}\n\n"
            f"### Throughput, frames per second\n\n{tp_md}\n{END}"
        )
        head, rest = text.split(BEGIN, 1)
        DOC.write_text(head + body + rest.split(END, 1)[1], encoding="utf-8")
        print(f"updated {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
