"""Tests of the segmenter: `origami.segment`, `origami.Segmenter` and `origami.Step`.

The demonstrations are generated (`origami.demonstration`): minimum-jerk moves of random duration, hinges of
one step starting a little apart, overshoot and settle, pauses of random length, tremor, sensor noise,
drift, spikes, irregular times and dropped readings, at the noise levels each preset states. The paper
numbers hinges from 1 and the project from 0, so the paper's "hinge 3" is hinge 2 here.
"""

from __future__ import annotations

import itertools
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import origami
from origami import OrigamiError, Segmenter, SegmentError, Step
from origami.demonstration import (
    TETRAHEDRON_CLOSED_RAD,
    TETRAHEDRON_SCENARIO,
    Demonstration,
    human_demonstration,
    random_scenario,
)

DOC = Path(__file__).resolve().parents[1] / "docs" / "segmenter.md"

# What each preset states it tolerates (docs/segmenter.md, origami_core::segment::PRESETS), as generator
# settings, and how close its set points come out.
TOLERATED: dict[str, dict[str, Any]] = {
    "expert": {
        "noise_deg": 0.25,
        "tremor_deg": 0.4,
        "drift_deg_per_min": 1.0,
        "move_s": (0.3, 1.5),
        "pause_s": (1.0, 3.0),
        "lead_s": 1.0,
        "min_move_deg": 10.0,
        "set_point_deg": 1.5,
    },
    "novice": {
        "noise_deg": 0.6,
        "tremor_deg": 1.5,
        "drift_deg_per_min": 2.0,
        "move_s": (0.5, 3.0),
        "pause_s": (3.0, 5.0),
        "lead_s": 3.0,
        "min_move_deg": 20.0,
        "set_point_deg": 2.0,
    },
}


def play(scenario: list[dict[int, float]], n_hinges: int, preset: str, **kwargs: Any) -> Demonstration:
    """The scenario played at the limits the preset tolerates (kwargs override the generator's settings)."""
    tol = {k: v for k, v in TOLERATED[preset].items() if k not in ("min_move_deg", "set_point_deg")}
    return human_demonstration(scenario, n_hinges, **{**tol, **kwargs})


def assert_recovered(steps: list[Step], demo: Demonstration, set_point_deg: float) -> None:
    found = [tuple(s.moved_hinges) for s in steps]
    assert found == [d.hinges for d in demo.steps]
    for s, d in zip(steps, demo.steps, strict=True):
        err = np.degrees(np.abs(s.targets - d.targets_rad)).max()
        assert err < set_point_deg, (s, d)
    # Each step is found during its move's pause: after the move started and before the next one starts.
    moves = [d.t_move_s for d in demo.steps[1:]] + [math.inf]
    for s, d, t_next in zip(steps, demo.steps, moves, strict=True):
        assert d.t_move_s < s.t_end < t_next
        assert s.t_start < d.t_arrive_s


def streamed(seg: Segmenter, times: np.ndarray, angles: np.ndarray) -> list[tuple[int, Step]]:
    """(sample index at which it was returned, step) for every step, pushing one sample at a time."""
    out = []
    for i, (t, row) in enumerate(zip(times, angles, strict=True)):
        step = seg.push(float(t), row)
        if step is not None:
            out.append((i, step))
    return out


# ----------------------------------------------------------------------------------------------------------
# The paper's scenario and random ones
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("rate_hz", [30.0, 100.0, 1000.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_tetrahedron_five_steps(rate_hz: float, seed: int) -> None:
    # Paper section 4.5: hinge 3; hinges 1 and 2 together; hinge 1; hinge 2; hinge 3 (1-based).
    demo = play(TETRAHEDRON_SCENARIO, 3, "expert", rate_hz=rate_hz, seed=seed, jitter=0.5)
    steps = origami.segment(demo.t_s, demo.angles_rad, preset="expert")
    assert [s.moved_hinges for s in steps] == [[2], [0, 1], [0], [1], [2]]
    assert_recovered(steps, demo, set_point_deg=1.0)
    np.testing.assert_allclose(steps[-1].targets, TETRAHEDRON_CLOSED_RAD, atol=math.radians(1.0))


@pytest.mark.parametrize("preset", ["expert", "novice"])
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n_hinges=st.integers(1, 20),
    n_steps=st.integers(1, 30),
    rate_hz=st.sampled_from([30.0, 100.0, 1000.0]),
)
def test_random_scenarios_are_recovered_exactly(
    preset: str, seed: int, n_hinges: int, n_steps: int, rate_hz: float
) -> None:
    rng = np.random.default_rng(seed)
    scenario = random_scenario(rng, n_hinges, n_steps, min_move_deg=TOLERATED[preset]["min_move_deg"])
    demo = play(
        scenario,
        n_hinges,
        preset,
        rate_hz=rate_hz,
        seed=rng,
        jitter=0.5,
        drop=0.02,
        spikes_per_min=2.0 / n_hinges,
    )
    steps = origami.segment(demo.t_s, demo.angles_rad, preset=preset)
    assert_recovered(steps, demo, set_point_deg=TOLERATED[preset]["set_point_deg"])


# ----------------------------------------------------------------------------------------------------------
# What is not a step
# ----------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("preset", ["expert", "novice"])
def test_no_step_from_noise_tremor_spikes_or_drift(preset: str) -> None:
    tol = TOLERATED[preset]
    trigger_deg = math.degrees(origami.SEGMENT_PRESETS[preset]["trigger"])
    # Ten minutes at rest: noise and tremor at the preset's limits, spikes every few seconds, and a drift of
    # 0.9 trigger over the whole run.
    demo = human_demonstration(
        [],
        8,
        lead_s=300.0,
        rate_hz=200.0,
        seed=5,
        noise_deg=tol["noise_deg"],
        tremor_deg=tol["tremor_deg"],
        drift_deg_per_min=0.9 * trigger_deg / 10.0,
        spikes_per_min=2.0,
        spike_deg=60.0,
        drop=0.05,
    )
    seg = Segmenter(8, preset=preset)
    assert seg.push_batch(demo.t_s, demo.angles_rad) == []
    assert seg.phase in ("stable", "transient")
    assert seg.initial is not None


def test_a_hinge_that_goes_and_comes_back_is_no_step() -> None:
    # Hinge 1 folds by 40 deg and unfolds again without a pause, between two real steps of hinge 0.
    scenario = [{0: math.radians(30)}, {1: math.radians(40)}, {1: 0.0}, {0: math.radians(60)}]
    demo = play(scenario, 2, "expert", rate_hz=200.0, seed=3, overshoot=(0.0, 0.0))
    t_back = demo.steps[2].t_move_s
    angles = demo.angles_rad.copy()
    # Delete the pause between the fold and the unfold: shift the unfold earlier.
    t_gap = demo.steps[2].t_move_s - demo.steps[1].t_arrive_s
    shift = int(t_gap * 200.0)
    i_back = int(np.searchsorted(demo.t_s, t_back))
    i_arrive = int(np.searchsorted(demo.t_s, demo.steps[1].t_arrive_s))
    angles[i_arrive : len(angles) - shift, 1] = angles[i_arrive + shift :, 1]
    assert i_back > i_arrive
    steps = origami.segment(demo.t_s, angles, preset="expert")
    assert [s.moved_hinges for s in steps] == [[0], [0]]


def test_hinges_moving_together_make_one_step() -> None:
    # Five hinges start within 0.3 s of each other and move for different times: one step.
    scenario = [{j: math.radians(20.0 + 10 * j) for j in range(5)}]
    demo = play(scenario, 6, "expert", rate_hz=500.0, seed=8, stagger_s=0.3, move_s=(0.4, 1.2))
    (step,) = origami.segment(demo.t_s, demo.angles_rad)
    assert step.moved_hinges == [0, 1, 2, 3, 4]
    assert not step.moved[5]


# ----------------------------------------------------------------------------------------------------------
# Streaming == batch
# ----------------------------------------------------------------------------------------------------------


def test_batch_and_streaming_agree_sample_for_sample() -> None:
    rng = np.random.default_rng(11)
    scenario = random_scenario(rng, 6, 12, min_move_deg=10.0)
    demo = play(scenario, 6, "expert", rate_hz=100.0, seed=rng, jitter=0.5, drop=0.05, spikes_per_min=1.0)
    batch = origami.segment(demo.t_s, demo.angles_rad)
    one_by_one = streamed(Segmenter(6), demo.t_s, demo.angles_rad)
    assert len(batch) == 12
    assert [s for _, s in one_by_one] == batch
    # Each step is returned at the very sample that completes its stable window.
    assert [i for i, _ in one_by_one] == [s.i_end for s in batch]
    for s in batch:
        assert (s.t_start, s.t_stable, s.t_end) == tuple(demo.t_s[[s.i_start, s.i_stable, s.i_end]])


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n_hinges=st.integers(1, 5),
    cuts=st.lists(st.integers(0, 400), max_size=6),
)
def test_streaming_equals_batch_in_any_split(seed: int, n_hinges: int, cuts: list[int]) -> None:
    rng = np.random.default_rng(seed)
    n = 400
    times = np.cumsum(rng.uniform(0.0, 0.04, n))
    levels = np.cumsum(rng.normal(0, 0.2, (n, n_hinges)) * (rng.random((n, n_hinges)) > 0.95), axis=0)
    angles = levels + rng.normal(0, 0.005, (n, n_hinges))
    angles[rng.random((n, n_hinges)) < 0.05] = np.nan
    kw = {"trigger": 0.1, "band": 0.02, "settle": 0.3}
    batch = origami.segment(times, angles, **kw)
    seg = Segmenter(n_hinges, **kw)
    pieces: list[Step] = []
    edges = [0, *sorted(cuts), n]
    for a, b in itertools.pairwise(edges):
        pieces += seg.push_batch(times[a:b], angles[a:b])
    assert pieces == batch
    assert seg.samples == n
    assert [s for _, s in streamed(Segmenter(n_hinges, **kw), times, angles)] == batch


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n_hinges=st.integers(1, 4))
def test_steps_satisfy_their_definition(seed: int, n_hinges: int) -> None:
    rng = np.random.default_rng(seed)
    n = 500
    times = np.cumsum(rng.uniform(0.005, 0.03, n))
    levels = np.cumsum(rng.normal(0, 0.3, (n, n_hinges)) * (rng.random((n, n_hinges)) > 0.97), axis=0)
    angles = levels + rng.normal(0, 0.004, (n, n_hinges))
    trigger, band, settle = 0.1, 0.02, 0.25
    steps = origami.segment(times, angles, trigger=trigger, band=band, settle=settle)
    previous = Segmenter(n_hinges, trigger=trigger, band=band, settle=settle)
    previous.push_batch(
        times[: steps[0].i_start] if steps else times, angles[: steps[0].i_start] if steps else angles
    )
    set_point = previous.set_point
    last_end = -1
    for s in steps:
        assert last_end < s.i_start <= s.i_stable <= s.i_end
        window = angles[s.i_stable : s.i_end + 1]
        np.testing.assert_allclose(s.targets, window.mean(axis=0), rtol=0, atol=1e-12)
        np.testing.assert_array_equal(s.spread, window.max(axis=0) - window.min(axis=0))
        assert (s.spread <= 2 * band).all()
        assert s.t_end - s.t_stable >= settle
        np.testing.assert_array_equal(s.moved, np.abs(s.targets - set_point) > trigger)
        assert s.moved.any()
        set_point, last_end = s.targets, s.i_end


# ----------------------------------------------------------------------------------------------------------
# Time, gaps and dropped readings
# ----------------------------------------------------------------------------------------------------------


def test_dropped_samples_and_readings() -> None:
    rng = np.random.default_rng(4)
    demo = play(random_scenario(rng, 5, 10, min_move_deg=10.0), 5, "expert", rate_hz=200.0, seed=rng)
    # Drop 20 % of the samples outright (irregular times) and 10 % of the remaining readings.
    keep = rng.random(len(demo.t_s)) > 0.2
    angles = demo.angles_rad[keep].copy()
    angles[rng.random(angles.shape) < 0.1] = np.nan
    steps = origami.segment(demo.t_s[keep], angles)
    assert_recovered(steps, demo, set_point_deg=1.5)


def test_a_gap_longer_than_settle_is_not_stable_time() -> None:
    seg = Segmenter(1, trigger=0.1, band=0.01, settle=0.5)
    seg.push_batch(np.array([0.0, 0.6]), np.zeros((2, 1)))
    assert seg.phase == "start"
    seg.push_batch(np.array([0.8, 1.1]), np.zeros((2, 1)))
    assert seg.phase == "stable"  # 0.6 .. 1.1 s: 0.5 s of samples at most 0.3 s apart
    # A move, then a single sample 2 s later at rest: not stable until 0.5 s of samples follow.
    seg.push_batch(np.array([1.2, 3.2]), np.array([[0.5], [0.5]]))
    assert seg.phase == "transient"
    assert seg.push(3.6, [0.5]) is None
    step = seg.push(3.7, [0.5])
    assert step is not None and step.t_stable == 3.2 and step.i_stable == 5


def test_a_hinge_never_read_keeps_nan_and_never_moves() -> None:
    demo = play([{0: 0.5}], 2, "expert", rate_hz=100.0, seed=0)
    angles = demo.angles_rad.copy()
    angles[:, 1] = np.nan
    (step,) = origami.segment(demo.t_s, angles)
    assert step.moved_hinges == [0]
    assert np.isnan(step.targets[1]) and np.isnan(step.spread[1])


# ----------------------------------------------------------------------------------------------------------
# Settings, presets and the object
# ----------------------------------------------------------------------------------------------------------


def test_presets_and_overrides() -> None:
    assert set(origami.SEGMENT_PRESETS) == {"novice", "expert"}
    expert = origami.SEGMENT_PRESETS["expert"]
    assert expert == pytest.approx({"trigger": math.radians(5), "band": math.radians(1.5), "settle": 0.5})
    seg = Segmenter(3)
    assert (seg.trigger, seg.band, seg.settle) == (expert["trigger"], expert["band"], expert["settle"])
    seg = Segmenter(3, preset="novice", settle=2.0)
    assert seg.settle == 2.0 and seg.trigger == origami.SEGMENT_PRESETS["novice"]["trigger"]
    seg = Segmenter(3, preset=None, **origami.SEGMENT_PRESETS["novice"])
    assert seg.band == origami.SEGMENT_PRESETS["novice"]["band"]
    with pytest.raises(SegmentError, match="trigger is not set") as e:
        Segmenter(3, preset=None, band=0.1, settle=1.0)
    assert e.value.setting == "trigger"
    with pytest.raises(SegmentError, match='no segmenter preset "master": the presets are novice, expert'):
        origami.segment(np.zeros(1), np.zeros((1, 1)), preset="master")
    assert "trigger=0.0873 rad (5.00 deg)" in repr(Segmenter(2))


def test_presets_are_documented() -> None:
    text = DOC.read_text(encoding="utf-8")
    for name, p in origami.SEGMENT_PRESETS.items():
        row = re.search(
            rf"^\| `{name}` \| ([\d.]+) deg \| \+-([\d.]+) deg \| ([\d.]+) s \|", text, flags=re.M
        )
        assert row, f"{DOC} has no table row for the {name} preset"
        trigger, band, settle = map(float, row.groups())
        assert (math.radians(trigger), math.radians(band), settle) == pytest.approx(
            (p["trigger"], p["band"], p["settle"])
        )


def test_segmenter_state_and_reset() -> None:
    demo = play(TETRAHEDRON_SCENARIO, 3, "expert", rate_hz=100.0, seed=2)
    seg = Segmenter(3)
    assert seg.phase == "start" and seg.initial is None and np.isnan(seg.set_point).all()
    steps = seg.push_batch(demo.t_s, demo.angles_rad)
    assert seg.samples == len(demo.t_s) and seg.phase == "stable"
    np.testing.assert_allclose(seg.initial, 0.0, atol=math.radians(0.5))
    np.testing.assert_array_equal(seg.set_point, steps[-1].targets)
    seg.reset()
    assert seg.samples == 0 and seg.phase == "start" and seg.initial is None
    assert seg.push_batch(demo.t_s, demo.angles_rad) == steps
    s = steps[1]
    assert s.n_hinges == 3 and s.moved.dtype == bool and s.targets.dtype == np.float64
    assert s != steps[0] and s == steps[1] and s != "a step"
    assert re.fullmatch(r"Step\(t [\d.]+-[\d.]+ s, moved \[0, 1\], targets \[.*\] deg\)", repr(s))
    # Arrays are the caller's: changing one does not change the step.
    s.targets[:] = 0.0
    assert s.targets.any()


def test_bad_input_is_a_segment_error_naming_the_sample() -> None:
    times = np.arange(10) * 0.1
    angles = np.zeros((10, 2))
    assert issubclass(SegmentError, OrigamiError)

    bad_t = times.copy()
    bad_t[7] = 0.3
    with pytest.raises(
        SegmentError, match=r"sample 7: time 0.3 s is earlier than the previous sample's 0.6"
    ) as e:
        origami.segment(bad_t, angles)
    assert (e.value.sample, e.value.hinge, e.value.setting) == (7, None, None)
    bad_t[7] = np.nan
    with pytest.raises(SegmentError, match="sample 7: time NaN is not finite"):
        origami.segment(bad_t, angles)
    bad_a = angles.copy()
    bad_a[4, 1] = -np.inf
    with pytest.raises(SegmentError, match=r"sample 4, hinge 1: angle -inf is infinite") as e:
        origami.segment(times, bad_a)
    assert (e.value.sample, e.value.hinge) == (4, 1)
    with pytest.raises(
        ValueError, match=r"times has shape \(10,\), angles \(9, 2\); expected \(T,\) and \(T, H\)"
    ):
        origami.segment(times, angles[:9])
    with pytest.raises(ValueError, match=r"angles \(10,\)"):
        origami.segment(times, angles[:, 0])
    with pytest.raises(SegmentError, match=r"band = -1: must be finite and > 0") as e:
        origami.segment(times, angles, band=-1.0)
    assert e.value.setting == "band"
    with pytest.raises(SegmentError, match=r"settle_s = 0: must be finite and > 0"):
        Segmenter(2, settle=0.0)
    with pytest.raises(SegmentError, match=r"n_hinges = -1"):
        Segmenter(-1)
    with pytest.raises(TypeError, match="angles must be a float64 array"):
        origami.segment(times, [["a", "b"]] * 10)

    seg = Segmenter(2)
    seg.push_batch(times[:5], angles[:5])
    with pytest.raises(ValueError, match=r"expected \(T,\) and \(T, 2\)"):
        seg.push_batch(times[5:], np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"angles has shape \(3,\); expected \(2,\)"):
        seg.push(0.5, [0.0, 0.0, 0.0])
    # A rejected batch leaves the state alone: the stream continues as if it had not been offered.
    with pytest.raises(SegmentError, match=r"sample 1: time 0.1 s is earlier"):
        seg.push_batch(np.array([0.5, 0.1]), np.zeros((2, 2)))
    with pytest.raises(SegmentError, match=r"sample 5: time 0.2 s is earlier than the previous sample's 0.4"):
        seg.push(0.2, [0.0, 0.0])
    assert seg.samples == 5
    seg.push_batch(times[5:], angles[5:])
    assert seg.samples == 10


def test_the_gil_is_released_and_threads_may_share_a_segmenter() -> None:
    import threading

    demo = play(TETRAHEDRON_SCENARIO, 3, "expert", rate_hz=1000.0, seed=0)
    want = origami.segment(demo.t_s, demo.angles_rad)
    results: list[list[Step]] = []

    def run() -> None:
        results.append(origami.segment(demo.t_s, demo.angles_rad))

    threads = [threading.Thread(target=run) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == [want] * 4
