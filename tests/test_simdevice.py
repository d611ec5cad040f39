"""The simulated sheet over a real pty, the scripted motions, and the sensor chain end to end."""

from __future__ import annotations

import itertools
import time

import numpy as np
import pytest

import origami
from origami import protocol
from origami.calibration import fit_channel
from origami.motions import MOTIONS
from origami.reader import SerialReader
from origami.simdevice import SensorModel, SimulatedSheet


@pytest.fixture
def board():
    with SimulatedSheet(motion="corner_fold", seed=7) as sim, SerialReader(sim.link_path) as reader:
        assert reader.wait_connected(2.0)
        yield sim, reader


def test_version_info_and_errors(board):
    _sim, reader = board
    assert reader.version().protocol == protocol.PROTOCOL_VERSION
    info = reader.info()
    assert (info.n_channels, info.n_heaters, info.max_rate_hz) == (32, 12, 46)
    assert reader.n_channels == 32
    assert reader.ping() >= 0
    with pytest.raises(protocol.CommandError) as err:
        reader.set_duty(12, 0.25)
    assert err.value.code == "channel"
    with pytest.raises(protocol.CommandError) as err:
        reader.stream(500)
    assert err.value.code == "range"


def test_stream_30hz_consecutive_and_values(board):
    sim, reader = board
    reader.info()
    t0 = time.monotonic()
    assert reader.stream(30) == 30
    frames = [reader.read_frame(1.0) for _ in range(30)]
    elapsed = time.monotonic() - t0
    assert all(f is not None for f in frames)
    seqs = [f.seq for f in frames]
    assert seqs == list(range(seqs[0], seqs[0] + 30))
    assert 0.7 < elapsed < 1.6  # about 1 s at 30 Hz
    assert reader.stats.gap == 0 and reader.stats.bad_lines == 0
    model = sim.model
    bound = model.sensitivity_ohm_per_rad.max() * model.play_width_rad / 2 + 6 * model.noise_ohm + 0.01
    for f in frames:
        ideal = model.ideal_resistance_ohm(sim.true_angles[f.seq])
        measured = f.resistances_ohm()
        connected = model.connected
        assert np.all(np.abs(measured[connected] - ideal[connected]) < bound)
        assert np.all(np.isnan(measured[~connected]))  # no gauge: HI
    reader.stop()


def test_watchdog_turns_heaters_off(board):
    sim, reader = board
    assert reader.set_watchdog(0.1) == pytest.approx(0.1)
    reader.set_duty(3, 0.5)
    reader.stream(30)
    t_sent = time.monotonic()
    assert sim.duty_permille[3] == 500
    deadline = time.monotonic() + 2.0
    fired = None
    while fired is None and time.monotonic() < deadline:
        fired = next(
            (e for e in reader.events if e.kind == "board" and e.detail.startswith("WATCHDOG")), None
        )
        time.sleep(0.01)
    assert fired is not None, "no WATCHDOG event"
    assert fired.board_event is not None and fired.board_event.fields == ("100",)
    assert fired.time_s - t_sent >= 0.09
    assert sim.duty_permille == (0,) * 12
    assert reader.read_frame(1.0) is not None  # streaming goes on
    assert sim.stats.watchdog_trips == 1


@pytest.mark.parametrize("name", sorted(MOTIONS))
def test_motions_are_rigid(name):
    pat = origami.load_pattern("sheet16")
    kin = origami.Kinematics(pat)
    motion = MOTIONS[name]
    assert motion.angles(0.0).shape == (pat.n_hinges,)
    assert np.allclose(motion.angles(0.0), 0) and np.allclose(motion.angles(motion.duration_s), 0)
    peak = max(np.abs(motion.angles(t)).max() for t in np.linspace(0, motion.duration_s, 301))
    assert peak > np.radians(59)
    for t in np.linspace(0.0, motion.duration_s, 301):
        assert np.abs(kin.closure_residual(motion.angles(t))).max() < 1e-9
    # and the check is not vacuous: one hinge of a folded line alone does not close
    lone = np.zeros(pat.n_hinges)
    lone[8] = np.pi / 2
    assert np.abs(kin.closure_residual(lone)).max() > 1e-3


def _hold_segments(motion, ts, settle_s):
    keys = motion.keyframes
    for (t0, a0), (t1, a1) in itertools.pairwise(keys):
        if a0 == a1 and t1 - t0 > settle_s + 0.3:
            yield (ts >= t0 + settle_s) & (ts <= t1)


@pytest.mark.parametrize("name", sorted(MOTIONS))
def test_end_to_end_chain(name):
    """sim frames -> MovingAverage -> fitted calibration -> angles -> reconstruct, against the truth."""
    pat = origami.load_pattern("sheet16")
    kin = origami.Kinematics(pat)
    model = SensorModel(pat.hinge_sensor, seed=11)
    rate_hz = 30.0
    sensors = pat.hinge_sensor
    # calibration sweep of every gauge: 0 -> +90 -> 0 -> -90 -> 0 deg
    t = np.arange(0.0, 8.0, 1 / rate_hz)
    sweep = np.interp(t, [0, 2, 4, 6, 8], [0, np.pi / 2, 0, -np.pi / 2, 0])
    raw = np.array([model.scan(np.full(pat.n_hinges, a)) for a in sweep]) / 1e3
    cals = [fit_channel(sweep, raw[:, ch]) for ch in sensors]
    for cal, ch in zip(cals, sensors, strict=True):
        assert cal.r0_ohm == pytest.approx(model.r0_ohm[ch], abs=0.03)  # settling + hysteresis bias
        assert cal.sensitivity_ohm_per_rad == pytest.approx(model.sensitivity_ohm_per_rad[ch], rel=0.02)
        # The sim's play width is 9 % of its 90 deg full scale: the fit must find it within 2 points.
        assert abs(cal.hysteresis_pct - 100 * model.play_width_rad / (np.pi / 2)) < 2.0
    motion = MOTIONS[name]
    ts = np.arange(0.0, motion.duration_s, 1 / rate_hz)
    truth = np.array([motion.angles(x) for x in ts])
    values = np.array([model.scan(a) for a in truth])
    frames = [
        protocol.parse_line(protocol.encode_frame(protocol.Frame(i, i, v))) for i, v in enumerate(values)
    ]
    ma = origami.MovingAverage(len(sensors), 16)
    measured = np.empty_like(truth)
    rec = np.empty_like(truth)
    tree = np.empty_like(truth)
    previous = None
    for i, frame in enumerate(frames):
        filtered = ma.process(frame.resistances_ohm()[sensors])
        measured[i] = [cal.angle(r) for cal, r in zip(cals, filtered, strict=True)]
        previous = kin.reconstruct(measured[i], initial=previous)
        rec[i] = previous
        tree[i] = kin.fold_angles(kin.fold(measured[i]))
    n_holds = 0
    err_rec, err_tree = [], []
    for mask in _hold_segments(motion, ts, settle_s=0.6):
        n_holds += 1
        e = np.degrees(rec[mask] - truth[mask])
        assert np.ptp(e, axis=0).max() < 5.0  # noise left after filtering, per hinge
        assert np.abs(e).max() < 10.0  # hysteresis offset (half the band) plus noise
        err_rec.append(e)
        err_tree.append(np.degrees(tree[mask] - truth[mask]))
    assert n_holds >= 2
    rms_rec = np.sqrt(np.mean(np.concatenate(err_rec) ** 2))
    rms_tree = np.sqrt(np.mean(np.concatenate(err_tree) ** 2))
    assert rms_rec < rms_tree


def test_cli_sim_device_parser():
    from origami.cli import _parser

    args = _parser().parse_args(["sim-device", "--motion", "w_shape", "--rate-hz", "30", "--seed", "3"])
    assert args.motion == "w_shape" and args.rate_hz == 30 and args.seed == 3
