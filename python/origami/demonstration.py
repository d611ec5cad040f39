"""Synthetic human-like folding demonstrations: for the segmenter's tests and benches, and for trying the
segmenter without a motion tracker or a sensing sheet.

A demonstration is a *scenario*, an ordered list of steps that each set some hinges to new angles, played as
a person would: every move is a minimum-jerk profile of random duration, the hinges of one step start a
little apart, each move overshoots and settles as a damped oscillation, and the pauses between moves have
random lengths. On top come physiological tremor (8-12 Hz), Gaussian sensor noise, optional slow drift,
noise spikes, irregular sample times and dropped readings. :func:`human_demonstration` returns the samples
with the ground truth (the noise-free pose after each step).

>>> import numpy as np
>>> demo = human_demonstration(TETRAHEDRON_SCENARIO, 3, rate_hz=100.0, seed=1)
>>> demo.angles_rad.shape == (len(demo.t_s), 3), len(demo.steps)
(True, 5)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "TETRAHEDRON_CLOSED_RAD",
    "TETRAHEDRON_SCENARIO",
    "DemoStep",
    "Demonstration",
    "human_demonstration",
    "minimum_jerk",
    "random_scenario",
]

TETRAHEDRON_CLOSED_RAD = math.pi - math.acos(1.0 / 3.0)
"""The fold angle that closes the four-tile tetrahedron (``tetra4``), about 109.47 deg."""

TETRAHEDRON_SCENARIO: list[dict[int, float]] = [
    {2: math.radians(60.0)},
    {0: math.radians(45.0), 1: math.radians(45.0)},
    {0: TETRAHEDRON_CLOSED_RAD},
    {1: TETRAHEDRON_CLOSED_RAD},
    {2: TETRAHEDRON_CLOSED_RAD},
]
"""The paper's five-step tetrahedron folding (section 4.5, Fig. 13), with hinges numbered from 0: the paper's
"hinge 3, then hinges 1 and 2 together, then hinge 1, hinge 2 and hinge 3" is hinge 2; hinges 0 and 1; hinge
0; hinge 1; hinge 2. The intermediate angles (60 and 45 deg) are read off the figure's shape."""


def minimum_jerk(s: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` clipped to [0, 1]: 0 to 1 with zero
    velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass
class DemoStep:
    """One step as it was played.

    Attributes
    ----------
    hinges : tuple of int
        The hinges it moves, ascending.
    targets_rad : (H,) float64, rad
        The noise-free pose once it has settled (drift included at ``t_arrive_s``).
    t_move_s : float
        When its first hinge starts moving, s.
    t_arrive_s : float
        When its last hinge arrives (before the overshoot dies down), s.
    """

    hinges: tuple[int, ...]
    targets_rad: np.ndarray
    t_move_s: float
    t_arrive_s: float


@dataclass
class Demonstration:
    """A generated demonstration.

    Attributes
    ----------
    t_s : (T,) float64, s
        Sample times, increasing.
    angles_rad : (T, H) float64, rad
        The hinge angles as recorded, NaN for dropped readings.
    start_rad : (H,) float64, rad
        The pose before the first step.
    steps : list of DemoStep
        The ground truth.
    """

    t_s: np.ndarray
    angles_rad: np.ndarray
    start_rad: np.ndarray
    steps: list[DemoStep] = field(default_factory=list)

    @property
    def n_hinges(self) -> int:
        return int(self.angles_rad.shape[1])


def random_scenario(
    rng: np.random.Generator,
    n_hinges: int,
    n_steps: int,
    *,
    min_move_deg: float,
    max_move_deg: float = 90.0,
    max_together: int = 3,
    limit_deg: float = 170.0,
) -> list[dict[int, float]]:
    """A random scenario: each step moves 1 to ``max_together`` distinct hinges by ``min_move_deg`` to
    ``max_move_deg`` (either sign), staying within +-``limit_deg``, starting from flat."""
    pose = np.zeros(n_hinges)
    scenario = []
    for _ in range(n_steps):
        k = int(rng.integers(1, min(max_together, n_hinges) + 1))
        step = {}
        for j in sorted(rng.choice(n_hinges, size=k, replace=False).tolist()):
            delta = math.radians(rng.uniform(min_move_deg, max_move_deg)) * rng.choice([-1.0, 1.0])
            if abs(pose[j] + delta) > math.radians(limit_deg):
                delta = -delta
            pose[j] += delta
            step[int(j)] = float(pose[j])
        scenario.append(step)
    return scenario


def human_demonstration(
    scenario: Sequence[Mapping[int, float]],
    n_hinges: int,
    *,
    start_rad: Sequence[float] | np.ndarray | None = None,
    rate_hz: float = 1000.0,
    seed: int | np.random.Generator = 0,
    move_s: tuple[float, float] = (0.3, 1.2),
    pause_s: tuple[float, float] = (1.5, 3.0),
    lead_s: float = 1.5,
    stagger_s: float = 0.15,
    overshoot: tuple[float, float] = (0.03, 0.15),
    overshoot_decay_s: float = 0.12,
    tremor_deg: float = 0.4,
    noise_deg: float = 0.25,
    drift_deg_per_min: float = 0.0,
    spikes_per_min: float = 0.0,
    spike_deg: float = 30.0,
    jitter: float = 0.0,
    drop: float = 0.0,
) -> Demonstration:
    """Plays ``scenario`` as a person would and records it.

    Parameters
    ----------
    scenario : sequence of {hinge: angle_rad}
        Per step, the hinges it moves and their new angles, rad.
    n_hinges : int
        H.
    start_rad : (H,) float64, rad, optional
        The starting pose (default flat).
    rate_hz : float, default 1000
        Mean sample rate, Hz.
    seed : int or numpy Generator
    move_s : (min, max), s
        Duration of each hinge's minimum-jerk move, uniform.
    pause_s : (min, max), s
        From the last hinge's arrival to the next step's first move, uniform.
    lead_s : float, s
        Rest before the first move and after the last arrival (plus the last pause).
    stagger_s : float, s
        The hinges of one step start up to this far apart.
    overshoot : (min, max)
        Overshoot as a fraction of each move, uniform: a damped 1.5-3 Hz oscillation after arrival.
    overshoot_decay_s : float, s
        Its time constant.
    tremor_deg : float, deg
        Peak tremor amplitude per hinge, at 8-12 Hz with a slowly varying envelope.
    noise_deg : float, deg
        Standard deviation of the white Gaussian sensor noise.
    drift_deg_per_min : float, deg/min
        Each hinge drifts linearly at up to this rate (random size and sign).
    spikes_per_min : float
        Single-sample noise spikes per minute per hinge, of up to ``spike_deg`` either way.
    jitter : float
        Sample times move by up to ``jitter / rate_hz / 2`` either way (irregular sampling; < 1).
    drop : float
        Probability that a reading is dropped (NaN).
    """
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    h = int(n_hinges)
    start = np.zeros(h) if start_rad is None else np.asarray(start_rad, dtype=np.float64).copy()
    if start.shape != (h,):
        raise ValueError(f"start_rad must have shape ({h},), got {start.shape}")

    # The timeline: when each hinge of each step moves, and for how long.
    moves: list[tuple[int, float, float, float, float]] = []  # (hinge, t0, duration, delta, overshoot)
    plan: list[tuple[tuple[int, ...], float, float]] = []
    pose = start.copy()
    t = lead_s
    for step in scenario:
        t_first, t_last = math.inf, t
        for j, target in sorted(step.items()):
            t0 = t + rng.uniform(0.0, stagger_s)
            d = rng.uniform(*move_s)
            moves.append((int(j), t0, d, float(target) - pose[j], rng.uniform(*overshoot)))
            pose[j] = target
            t_first, t_last = min(t_first, t0), max(t_last, t0 + d)
        plan.append((tuple(sorted(int(j) for j in step)), t_first, t_last))
        t = t_last + rng.uniform(*pause_s)
    duration = t + lead_s

    n = int(duration * rate_hz) + 1
    times = np.arange(n) / rate_hz
    if jitter:
        times = times + rng.uniform(-0.5, 0.5, n) * (jitter / rate_hz)
    angles = np.empty((n, h))
    increments = np.zeros((n, h))
    drift = rng.uniform(-1.0, 1.0, h) * math.radians(drift_deg_per_min) / 60.0
    for j in range(h):
        col = np.full(n, start[j])
        for _, t0, d, delta, os in (m for m in moves if m[0] == j):
            i0, i1 = np.searchsorted(times, [t0, t0 + d])
            col[i0:i1] += delta * minimum_jerk((times[i0:i1] - t0) / d)
            increments[i1, j] += delta
            i2 = np.searchsorted(times, t0 + d + 8.0 * overshoot_decay_s)
            tau = times[i1:i2] - (t0 + d)
            freq = rng.uniform(1.5, 3.0)
            col[i1:i2] += delta * os * np.exp(-tau / overshoot_decay_s) * np.sin(2.0 * math.pi * freq * tau)
        col += np.cumsum(increments[:, j])
        col += drift[j] * times
        if tremor_deg:
            f = rng.uniform(8.0, 12.0)
            envelope = 0.7 + 0.3 * np.sin(
                2.0 * math.pi * rng.uniform(0.05, 0.3) * times + rng.uniform(0, 6.3)
            )
            col += (
                math.radians(tremor_deg) * envelope * np.sin(2.0 * math.pi * f * times + rng.uniform(0, 6.3))
            )
        if noise_deg:
            col += rng.normal(0.0, math.radians(noise_deg), n)
        if spikes_per_min:
            k = rng.poisson(spikes_per_min * duration / 60.0)
            where = rng.integers(0, n, k)
            col[where] += np.radians(rng.uniform(-spike_deg, spike_deg, k))
        angles[:, j] = col
    if drop:
        angles[rng.random((n, h)) < drop] = np.nan

    truth = []
    pose = start.copy()
    for (hinges, t_first, t_last), step in zip(plan, scenario, strict=True):
        for j, target in step.items():
            pose[j] = target
        truth.append(DemoStep(hinges, pose + drift * t_last, t_first, t_last))
    return Demonstration(t_s=times, angles_rad=angles, start_rad=start, steps=truth)
