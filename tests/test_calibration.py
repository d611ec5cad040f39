"""Calibration: fits of simulated sweeps with the paper's sensor figures, the database, the CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from origami.calibration import CalibrationDB, CalibrationError, fit_channel, read_sweep_csv

# The paper's strain gauges: 120 ohm, about 6 mOhm/deg, 9 % hysteresis, 12 mOhm noise (std).
R0 = 120.0
S_PER_DEG = 0.006
S = S_PER_DEG * 180.0 / math.pi
HYST_PCT = 9.0
NOISE = 0.012


def sweep(
    s_pos: float = S, s_neg: float = S, hyst_pct: float = HYST_PCT, cycles: int = 3, seed: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat -> +90 -> -90 -> flat sweeps of a simulated sensor with a constant hysteresis band."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, cycles * 8.0, cycles * 800)
    angle = np.radians(90.0) * np.sin(2 * np.pi * t / 8.0)
    # Dwell at flat so R0 has samples: clip the sine's neighbourhood of zero crossings a little.
    angle = np.where(np.abs(angle) < np.radians(1.0), 0.0, angle)
    clean = np.where(angle >= 0, s_pos * angle, s_neg * angle)
    full_scale = np.abs(clean).max()
    direction = np.sign(np.gradient(angle))
    band = 0.5 * hyst_pct / 100.0 * full_scale * -direction
    r = R0 + clean + band + rng.normal(0.0, NOISE, t.shape)
    return t, angle, r


def test_fit_recovers_the_papers_sensor() -> None:
    _, angle, r = sweep()
    cal = fit_channel(angle, r)
    assert cal.sensitivity_ohm_per_rad == pytest.approx(S, rel=0.02)
    assert cal.r0_ohm == pytest.approx(R0, rel=0.02)
    assert abs(cal.hysteresis_pct - HYST_PCT) < 2.0
    # One slope suffices when both directions agree.
    assert cal.sensitivity_pos_ohm_per_rad == cal.sensitivity_neg_ohm_per_rad
    # Inverting the fit recovers the angle to within the hysteresis half-band (4.5 % of the 90 deg full
    # scale) and the noise (12 mOhm = 2 deg std), added in quadrature.
    err = np.degrees(cal.angle(r) - angle)
    half_band_deg = HYST_PCT / 100 * 90 / 2
    noise_deg = NOISE / S_PER_DEG
    assert np.sqrt(np.mean(err**2)) < 1.1 * math.hypot(half_band_deg, noise_deg)


def test_directions_fitted_separately_when_they_differ() -> None:
    _, angle, r = sweep(s_pos=1.2 * S, s_neg=0.8 * S, hyst_pct=0.0)
    cal = fit_channel(angle, r)
    assert cal.sensitivity_pos_ohm_per_rad == pytest.approx(1.2 * S, rel=0.02)
    assert cal.sensitivity_neg_ohm_per_rad == pytest.approx(0.8 * S, rel=0.02)
    err = np.degrees(cal.angle(r) - angle)
    assert np.sqrt(np.mean(err**2)) < 1.1 * NOISE / S_PER_DEG


@pytest.mark.parametrize(
    ("angle", "r", "message"),
    [
        (np.linspace(0.1, 1.0, 50), np.linspace(120, 121, 50), "within 2 deg of flat"),
        (np.zeros(50), np.full(50, 120.0), "covers only"),
        (np.zeros(3), np.zeros(4), "equal-length"),
        (np.array([0.0, np.nan, 0.0]), np.zeros(3), "NaN"),
    ],
)
def test_bad_sweeps_are_named(angle: np.ndarray, r: np.ndarray, message: str) -> None:
    with pytest.raises(CalibrationError, match=message):
        fit_channel(angle, r)


def write_csv(path: Path, t: np.ndarray, angle: np.ndarray, channels: dict[int, np.ndarray]) -> None:
    cols = ["t_s", "angle_rad", *[f"ch{c}" for c in channels]]
    rows = np.column_stack([t, angle, *channels.values()])
    path.write_text(
        ",".join(cols) + "\n" + "\n".join(",".join(f"{x:.9g}" for x in row) for row in rows) + "\n"
    )


def test_database_round_trip_and_angles(tmp_path: Path) -> None:
    _, angle, r = sweep()
    db = CalibrationDB()
    db.set("sheetA", 3, fit_channel(angle, r))
    db.set("sheetA", 7, fit_channel(angle, r + 0.5))
    path = db.save(tmp_path / "cal.json")
    again = CalibrationDB.load(path)
    assert again.to_json() == db.to_json()
    frames = np.column_stack([r, r + 0.5])[:10]
    np.testing.assert_allclose(
        again.angles("sheetA", [3, 7], frames)[:, 0],
        again.angles("sheetA", [7], frames[:, 1:])[:, 0],
        atol=1e-9,
    )
    with pytest.raises(CalibrationError, match="no calibration for device 'sheetA' channel 4"):
        again.get("sheetA", 4)
    data = json.loads(path.read_text())
    data["origami_calibration_version"] = 99
    with pytest.raises(CalibrationError, match="version is 99"):
        CalibrationDB.from_json(data)
    data["origami_calibration_version"] = 1
    del data["devices"]["sheetA"]["3"]["r0_ohm"]
    with pytest.raises(CalibrationError, match=r"channel 3.*missing \['r0_ohm'\]"):
        CalibrationDB.from_json(data)


def test_csv_errors_name_the_place(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,angle_rad,ch0\n0,0,120\n0.1,x,120\n")
    with pytest.raises(CalibrationError, match=r"bad\.csv:3"):
        read_sweep_csv(bad)
    bad.write_text("t_s,ch0\n0,120\n")
    with pytest.raises(CalibrationError, match=r"no 'angle_rad' column"):
        read_sweep_csv(bad)


def test_cli_calibrate_writes_the_database(tmp_path: Path) -> None:
    t, angle, r = sweep()
    write_csv(tmp_path / "sweep.csv", t, angle, {0: r, 1: r + 1.0})
    cmd = [
        sys.executable,
        "-m",
        "origami",
        "calibrate",
        "sweep.csv",
        "--device",
        "sheetA",
        "--db",
        "cal.json",
    ]
    result = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "ch0" in result.stdout and "mOhm/deg" in result.stdout
    db = CalibrationDB.load(tmp_path / "cal.json")
    assert db.get("sheetA", 1).r0_ohm == pytest.approx(R0 + 1.0, rel=0.001)
    assert db.get("sheetA", 0).sensitivity_ohm_per_rad == pytest.approx(S, rel=0.02)
