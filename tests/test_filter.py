"""Tests of the streaming filters `origami.MovingAverage`, `origami.OnePole` and `origami.Median`.

Expectations come from numpy references written here (trailing means by cumulative sums, medians by
``np.median`` over sliding windows), closed forms (ramps, step responses) and, for noise, the paper's
figures: white noise of 12 mOhm standard deviation (75 mOhm peak to peak) at 6 mOhm/deg, which its moving
average brings below 5 deg peak to peak.
"""

from __future__ import annotations

import itertools
import math
import re
import threading
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import origami
from origami import FilterError, Median, MovingAverage, OnePole, OrigamiError

Filter = MovingAverage | OnePole | Median

RATE_HZ = 100.0
NOISE_STD_OHM = 0.012  # paper section 4.2: standard deviation of an unfolded sensor's reading
NOISE_P2P_OHM = 0.075  # and its peak to peak
SENSITIVITY_OHM_PER_DEG = 0.006
PAPER_P2P_AFTER_MA_DEG = 5.0
MA_WINDOW = 20  # 0.2 s at 100 Hz: zeros at multiples of 5 Hz
MEDIAN_WINDOW = 21
ONE_POLE_ALPHA = 2.0 / (MA_WINDOW + 1)  # the one-pole with the moving average's delay and noise gain
ONE_POLE_CUTOFF_HZ = -math.log1p(-ONE_POLE_ALPHA) * RATE_HZ / (2.0 * math.pi)

DOC = Path(__file__).resolve().parents[1] / "docs" / "filtering.md"

# ----------------------------------------------------------------------------------------------------------
# Helpers
# ----------------------------------------------------------------------------------------------------------


def make(kind: str, channels: int, window: int = 5) -> Filter:
    """A filter of each kind with a window-like size: the one-pole gets alpha = 2 / (window + 1), which
    has the moving average's delay (window >= 2, so that alpha < 1)."""
    if kind == "moving_average":
        return MovingAverage(channels, window)
    if kind == "median":
        return Median(channels, window | 1)
    alpha = 2.0 / (max(window, 2) + 1)
    return OnePole(channels, -math.log1p(-alpha) * RATE_HZ / (2 * math.pi), RATE_HZ)


KINDS = ["moving_average", "one_pole", "median"]


def trailing_mean(x: np.ndarray, window: int) -> np.ndarray:
    """(T, C) -> the mean of the last `window` rows at each row (of fewer at the start)."""
    c = np.cumsum(x, axis=0)
    out = c.copy()
    out[window:] -= c[:-window]
    counts = np.minimum(np.arange(1, len(x) + 1), window)
    return out / counts[:, None]


def trailing_median(x: np.ndarray, window: int) -> np.ndarray:
    """(T, C) -> the median of the last `window` rows at each row (of fewer at the start)."""
    out = np.empty_like(x)
    for t in range(min(window - 1, len(x))):
        out[t] = np.median(x[: t + 1], axis=0)
    if len(x) >= window:
        views = np.lib.stride_tricks.sliding_window_view(x, window, axis=0)
        out[window - 1 :] = np.median(views, axis=-1)
    return out


def white_noise_ohm(frames: int, channels: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(frames, channels) readings of unfolded sensors: R0 per channel plus the paper's white noise."""
    rng = np.random.default_rng(seed)
    r0_ohm = rng.uniform(100.0, 400.0, channels)
    return r0_ohm + rng.normal(0.0, NOISE_STD_OHM, (frames, channels)), r0_ohm


def p2p(x: np.ndarray) -> np.ndarray:
    return x.max(axis=0) - x.min(axis=0)


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


def signals(max_frames: int = 60) -> st.SearchStrategy[np.ndarray]:
    shape = st.tuples(st.integers(0, max_frames), st.integers(1, 5))
    return hnp.arrays(np.float64, shape, elements=finite)


# ----------------------------------------------------------------------------------------------------------
# Construction, properties, errors
# ----------------------------------------------------------------------------------------------------------


def test_exported_and_described() -> None:
    for cls in (MovingAverage, OnePole, Median, FilterError):
        assert getattr(origami, cls.__name__) is cls
    assert issubclass(FilterError, OrigamiError)
    ma, med = MovingAverage(20, 10), Median(3, 21)
    assert (ma.channels, ma.window, ma.delay_samples) == (20, 10, 4.5)
    assert (med.channels, med.window, med.delay_samples) == (3, 21, 10.0)
    op = OnePole(4, 2.0, 100.0)
    assert (op.channels, op.cutoff_hz, op.rate_hz) == (4, 2.0, 100.0)
    assert op.alpha == pytest.approx(1.0 - math.exp(-2.0 * math.pi * 2.0 / 100.0), rel=1e-15)
    assert op.delay_samples == pytest.approx((1.0 - op.alpha) / op.alpha, rel=1e-12)
    assert repr(ma) == "MovingAverage(channels=20, window=10)"
    assert repr(med) == "Median(channels=3, window=21)"
    assert repr(op) == "OnePole(channels=4, cutoff_hz=2, rate_hz=100)"
    for f in (ma, op, med):
        with pytest.raises(AttributeError):
            f.channels = 2  # type: ignore[misc]


@pytest.mark.parametrize(
    ("make_filter", "parameter", "reason"),
    [
        (lambda: MovingAverage(0, 3), "channels", "at least 1 channel"),
        (lambda: MovingAverage(-2, 3), "channels", "positive integer"),
        (lambda: MovingAverage(3, 0), "window", "at least 1 sample"),
        (lambda: MovingAverage(3, -1), "window", "positive integer"),
        (lambda: Median(0, 3), "channels", "at least 1 channel"),
        (lambda: Median(3, 0), "window", "at least 1 sample"),
        (lambda: Median(3, 4), "window", "must be odd"),
        (lambda: OnePole(0, 1.0, 100.0), "channels", "at least 1 channel"),
        (lambda: OnePole(2, 50.0, 100.0), "cutoff_hz", "Nyquist"),
        (lambda: OnePole(2, 80.0, 100.0), "cutoff_hz", "Nyquist"),
        (lambda: OnePole(2, 0.0, 100.0), "cutoff_hz", "finite and > 0"),
        (lambda: OnePole(2, math.nan, 100.0), "cutoff_hz", "finite and > 0"),
        (lambda: OnePole(2, 1.0, 0.0), "rate_hz", "finite and > 0"),
        (lambda: OnePole(2, 1.0, math.inf), "rate_hz", "finite and > 0"),
    ],
)
def test_bad_construction_names_the_parameter(
    make_filter: Callable[[], Filter], parameter: str, reason: str
) -> None:
    with pytest.raises(FilterError, match=reason) as info:
        make_filter()
    assert str(info.value).startswith(f"{parameter} = ")
    assert info.value.parameter == parameter
    assert info.value.channel is None
    assert info.value.frame is None


@pytest.mark.parametrize("kind", KINDS)
def test_non_finite_sample_is_named_and_changes_nothing(kind: str) -> None:
    f, twin = make(kind, 3), make(kind, 3)
    rng = np.random.default_rng(1)
    warm = rng.normal(size=(7, 3))
    f.process(warm)
    twin.process(warm)

    bad = rng.normal(size=(4, 3))
    bad[2, 1] = np.nan
    out = np.full((4, 3), -1.0)
    with pytest.raises(FilterError, match=r"channel 1 in frame 2 is not finite \(NaN\)") as info:
        f.process(bad, out=out)
    assert (info.value.channel, info.value.frame, info.value.parameter) == (1, 2, None)
    assert np.all(out == -1.0), "nothing is written on error"
    with pytest.raises(FilterError, match=r"channel 2 is not finite \(-inf\)") as info:
        f.process([0.0, 1.0, -np.inf])
    assert (info.value.channel, info.value.frame) == (2, None)

    more = rng.normal(size=(9, 3))
    np.testing.assert_array_equal(f.process(more), twin.process(more))


# ----------------------------------------------------------------------------------------------------------
# Shapes, dtypes, out=
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", KINDS)
def test_shapes(kind: str) -> None:
    f = make(kind, 4)
    one = f.process(np.arange(4.0))
    assert one.shape == (4,)
    assert one.dtype == np.float64
    assert f.process(np.ones((6, 4))).shape == (6, 4)
    assert f.process(np.ones((0, 4))).shape == (0, 4)
    for bad in [np.ones(3), np.ones(5), np.ones((6, 3)), np.ones((2, 3, 4)), np.float64(1.0)]:
        with pytest.raises(ValueError, match=r"expected \(4,\) or \(T, 4\)"):
            f.process(bad)


@pytest.mark.parametrize("kind", KINDS)
def test_inputs_are_converted_when_needed(kind: str) -> None:
    rng = np.random.default_rng(2)
    x = rng.normal(size=(30, 6))
    want = make(kind, 3).process(x[:, ::2].copy())
    # Strided, Fortran-ordered, float32, int and list input all give the contiguous float64 result.
    np.testing.assert_array_equal(make(kind, 3).process(x[:, ::2]), want)
    np.testing.assert_array_equal(make(kind, 3).process(np.asfortranarray(x[:, ::2])), want)
    x32 = x[:, ::2].astype(np.float32)
    np.testing.assert_array_equal(make(kind, 3).process(x32), make(kind, 3).process(x32.astype(np.float64)))
    ints = [[1, 2, 3], [4, 5, 6]]
    np.testing.assert_array_equal(make(kind, 3).process(ints), make(kind, 3).process(np.array(ints, float)))
    with pytest.raises(TypeError, match="x must be a float64 array"):
        make(kind, 3).process([["a", "b", "c"]])
    x_before = x.copy()
    make(kind, 6).process(x)
    np.testing.assert_array_equal(x, x_before)


@pytest.mark.parametrize("kind", KINDS)
def test_out_is_written_in_place(kind: str) -> None:
    rng = np.random.default_rng(3)
    x = rng.normal(size=(25, 3))
    want = make(kind, 3).process(x)
    out = np.empty((25, 3))
    assert make(kind, 3).process(x, out=out) is out
    np.testing.assert_array_equal(out, want)
    # out may be the input itself.
    y = x.copy()
    assert make(kind, 3).process(y, out=y) is y
    np.testing.assert_array_equal(y, want)
    frame = np.empty(3)
    assert make(kind, 3).process(x[0], out=frame) is frame
    np.testing.assert_array_equal(frame, want[0])

    f = make(kind, 3)
    with pytest.raises(ValueError, match=r"out has shape \[25, 2\], expected \[25, 3\]"):
        f.process(x, out=np.empty((25, 2)))
    with pytest.raises(TypeError, match="out must be a float64 numpy array"):
        f.process(x, out=np.empty((25, 3), np.float32))
    with pytest.raises(ValueError, match="C-contiguous"):
        f.process(x, out=np.empty((3, 25)).T)
    frozen = np.empty((25, 3))
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="out cannot be written"):
        f.process(x, out=frozen)
    # None of the failed calls moved the filter on.
    np.testing.assert_array_equal(f.process(x), want)


# ----------------------------------------------------------------------------------------------------------
# Properties
# ----------------------------------------------------------------------------------------------------------


@settings(max_examples=80, deadline=None)
@given(
    kind=st.sampled_from(KINDS),
    window=st.integers(1, 12),
    x=signals(),
    cuts=st.lists(st.integers(0, 60), max_size=5),
)
def test_streaming_equals_batch(kind: str, window: int, x: np.ndarray, cuts: list[int]) -> None:
    t, c = x.shape
    whole = make(kind, c, window).process(x)
    f = make(kind, c, window)
    streamed = np.array([f.process(row) for row in x]).reshape(t, c)
    np.testing.assert_array_equal(streamed, whole)
    f = make(kind, c, window)
    edges = sorted({0, t, *(min(k, t) for k in cuts)})
    pieces = [f.process(x[a:b]) for a, b in itertools.pairwise(edges)]
    np.testing.assert_array_equal(np.concatenate(pieces) if pieces else np.empty((0, c)), whole)


@settings(max_examples=60, deadline=None)
@given(
    kind=st.sampled_from(KINDS),
    window=st.integers(1, 16),
    levels=hnp.arrays(np.float64, st.integers(1, 5), elements=st.floats(-1e6, 1e6)),
    frames=st.integers(1, 60),
)
def test_constant_passes_unchanged(kind: str, window: int, levels: np.ndarray, frames: int) -> None:
    x = np.tile(levels, (frames, 1))
    np.testing.assert_array_equal(make(kind, len(levels), window).process(x), x)


@settings(max_examples=60, deadline=None)
@given(
    window=st.integers(1, 40),
    start=st.integers(-(10**6), 10**6),
    slope=st.integers(-1000, 1000),
    frames=st.integers(1, 200),
)
def test_moving_average_of_a_ramp_is_exact(window: int, start: int, slope: int, frames: int) -> None:
    n = np.arange(frames)
    x = (start + slope * n).astype(np.float64)[:, None]
    k = np.minimum(n + 1, window)
    # The mean of a ramp's last k points is their middle one.
    np.testing.assert_array_equal(MovingAverage(1, window).process(x)[:, 0], x[:, 0] - slope * (k - 1) / 2)


@settings(max_examples=60, deadline=None)
@given(window=st.integers(1, 20), x=signals(120))
def test_moving_average_matches_numpy(window: int, x: np.ndarray) -> None:
    got = MovingAverage(x.shape[1], window).process(x)
    np.testing.assert_allclose(got, trailing_mean(x, window), rtol=0, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(half=st.integers(0, 10), x=signals(120), ties=st.booleans())
def test_median_matches_numpy(half: int, x: np.ndarray, ties: bool) -> None:
    window = 2 * half + 1
    x = np.round(x / 300.0) if ties else x
    np.testing.assert_array_equal(Median(x.shape[1], window).process(x), trailing_median(x, window))


@settings(max_examples=40, deadline=None)
@given(
    half=st.integers(1, 10),
    level=st.floats(-10, 10),
    spikes=st.lists(st.tuples(st.integers(0, 30), st.floats(-1e6, 1e6)), min_size=1, max_size=8),
)
def test_median_removes_single_spikes(half: int, level: float, spikes: list[tuple[int, float]]) -> None:
    window = 2 * half + 1
    parts = []
    for gap, spike in spikes:  # spikes at least a window apart, after the first window
        parts += [np.full(window + gap, level), [spike]]
    x = np.concatenate([*parts, np.full(window, level)])[:, None]
    np.testing.assert_array_equal(Median(1, window).process(x), np.full_like(x, level))


def test_median_keeps_a_step_sharp() -> None:
    x = np.r_[np.zeros(30), np.ones(30)][:, None]
    y = Median(1, 7).process(x)[:, 0]
    # A pure delay of (W - 1) / 2 = 3 samples, no smearing.
    np.testing.assert_array_equal(y, np.r_[np.zeros(33), np.ones(27)])


@pytest.mark.parametrize("cutoff_hz", [0.5, 2.0, 10.0, 49.0])
def test_one_pole_step_response(cutoff_hz: float) -> None:
    f = OnePole(1, cutoff_hz, RATE_HZ)
    x = np.r_[0.0, np.ones(400)][:, None]
    n = np.arange(401)
    np.testing.assert_allclose(f.process(x)[:, 0], 1.0 - (1.0 - f.alpha) ** n, rtol=0, atol=1e-13)


def test_one_pole_first_sample_initialises_the_state() -> None:
    f = OnePole(2, 1.0, RATE_HZ)
    np.testing.assert_array_equal(f.process([3.0, -7.5]), [3.0, -7.5])
    f.process([1.0, 1.0])
    f.reset()
    np.testing.assert_array_equal(f.process([4.0, 2.0]), [4.0, 2.0])


@pytest.mark.parametrize("kind", KINDS)
def test_delay_samples_is_the_lag_on_a_ramp(kind: str) -> None:
    f = make(kind, 1, 9)
    slope = 0.25
    x = slope * np.arange(2000.0)[:, None]
    y = f.process(x)[:, 0]
    # Once settled, the output is the input delay_samples ago.
    lag = (x[-1000:, 0] - y[-1000:]) / slope
    np.testing.assert_allclose(lag, f.delay_samples, rtol=1e-9)


@pytest.mark.parametrize("kind", KINDS)
def test_reset_starts_afresh(kind: str) -> None:
    rng = np.random.default_rng(4)
    f = make(kind, 3, 6)
    f.process(rng.normal(size=(40, 3)))
    f.reset()
    x = rng.normal(size=(40, 3))
    np.testing.assert_array_equal(f.process(x), make(kind, 3, 6).process(x))


@pytest.mark.parametrize("kind", KINDS)
def test_shared_between_threads(kind: str) -> None:
    """Threads feeding one filter never see torn state: a constant stream stays constant."""
    f = make(kind, 50, 9)
    frames = np.full((64, 50), 2.5)
    bad: list[float] = []

    def work() -> None:
        for _ in range(100):
            y = f.process(frames)
            if not np.all(y == 2.5):
                bad.append(float(y.max()))

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not bad


# ----------------------------------------------------------------------------------------------------------
# The paper's noise figures
# ----------------------------------------------------------------------------------------------------------

HOUR_FRAMES = int(3600 * RATE_HZ)
NOISE_CHANNELS = 4


@pytest.fixture(scope="module")
def noise() -> tuple[np.ndarray, np.ndarray]:
    """One hour at 100 Hz of four unfolded sensors: (T, 4) ohm, and their R0."""
    return white_noise_ohm(HOUR_FRAMES, NOISE_CHANNELS, seed=20240611)


def settled_deg(y: np.ndarray, r0_ohm: np.ndarray, skip: int = 1000) -> np.ndarray:
    """Readings minus R0 in degrees, after the first `skip` frames (start-up)."""
    return (y[skip:] - r0_ohm) / SENSITIVITY_OHM_PER_DEG


def test_raw_noise_matches_the_paper(noise: tuple[np.ndarray, np.ndarray]) -> None:
    x, r0 = noise
    deg = settled_deg(x, r0)
    np.testing.assert_allclose(deg.std(axis=0), NOISE_STD_OHM / SENSITIVITY_OHM_PER_DEG, rtol=0.01)
    # The paper's 75 mOhm peak to peak is that of a short record: about 6.3 sigma, the range of ~1,000
    # samples. Over 10 s windows (1,000 frames) the simulated noise has the same.
    windows = deg[: len(deg) // 1000 * 1000].reshape(-1, 1000, NOISE_CHANNELS)
    median_p2p_deg = np.median(windows.max(axis=1) - windows.min(axis=1))
    assert median_p2p_deg == pytest.approx(NOISE_P2P_OHM / SENSITIVITY_OHM_PER_DEG, rel=0.1)


def test_moving_average_meets_the_papers_5_deg(noise: tuple[np.ndarray, np.ndarray]) -> None:
    x, r0 = noise
    deg = settled_deg(MovingAverage(NOISE_CHANNELS, MA_WINDOW).process(x), r0)
    # Over the whole hour, worst case of every channel, not just a short record.
    assert np.all(p2p(deg) < PAPER_P2P_AFTER_MA_DEG), p2p(deg)
    # White noise averaged over W samples: std / sqrt(W).
    raw_std_deg = NOISE_STD_OHM / SENSITIVITY_OHM_PER_DEG
    np.testing.assert_allclose(deg.std(axis=0), raw_std_deg / math.sqrt(MA_WINDOW), rtol=0.03)


def test_one_pole_reduces_noise_as_theory_says(noise: tuple[np.ndarray, np.ndarray]) -> None:
    x, r0 = noise
    f = OnePole(NOISE_CHANNELS, ONE_POLE_CUTOFF_HZ, RATE_HZ)
    assert f.alpha == pytest.approx(ONE_POLE_ALPHA, rel=1e-12)
    deg = settled_deg(f.process(x), r0)
    # Output variance of y += a (x - y) on white noise: a / (2 - a) of the input's.
    factor = math.sqrt((2.0 - f.alpha) / f.alpha)
    reduction = NOISE_STD_OHM / SENSITIVITY_OHM_PER_DEG / deg.std(axis=0)
    assert np.all(reduction >= 0.97 * factor), (reduction, factor)


def test_median_reduces_noise_as_theory_says(noise: tuple[np.ndarray, np.ndarray]) -> None:
    x, r0 = noise
    deg = settled_deg(Median(NOISE_CHANNELS, MEDIAN_WINDOW).process(x), r0)
    # The sample median of W Gaussian values has variance ~ pi sigma^2 / (2 W) (a bit less for small W).
    factor = math.sqrt(2.0 * MEDIAN_WINDOW / math.pi)
    reduction = NOISE_STD_OHM / SENSITIVITY_OHM_PER_DEG / deg.std(axis=0)
    assert np.all(reduction >= 0.97 * factor), (reduction, factor)


# ----------------------------------------------------------------------------------------------------------
# The documentation's examples
# ----------------------------------------------------------------------------------------------------------


def doc_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


def test_doc_has_examples() -> None:
    assert doc_blocks(), "docs/filtering.md should show the API in a python block"


@pytest.mark.parametrize("index", range(len(doc_blocks())))
def test_doc_example_runs(index: int) -> None:
    exec(compile(doc_blocks()[index], f"docs/filtering.md python block {index}", "exec"), {})
