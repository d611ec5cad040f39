"""Bend-sensor calibration: sweep recordings to per-channel fits, and a versioned JSON database of them.

A strain-gauge hinge sensor changes resistance nearly linearly with the fold angle (the paper measures
about 6 mOhm/deg on 120-ohm gauges, with about 9 % hysteresis of full scale). A calibration sweep records a
reference angle (from an encoder) and each channel's resistance while the hinge is folded up and back.
:func:`fit_channel` turns one channel's sweep into a :class:`ChannelCalibration`; :class:`CalibrationDB`
stores them keyed by device and channel; :meth:`CalibrationDB.angles` converts frames of resistances to
fold angles. The fits are a handful of vectorised least-squares solves, so they run in numpy.
"""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from origami._core import OrigamiError

__all__ = [
    "CalibrationDB",
    "CalibrationError",
    "ChannelCalibration",
    "Sweep",
    "fit_channel",
    "invert",
    "read_sweep_csv",
]

DB_VERSION = 1
# Readings within this of flat count as "unfolded" for R0.
FLAT_BAND_RAD = math.radians(2.0)
# Fit the two bending directions separately when their sensitivities differ by more than this.
SPLIT_DIRECTIONS_REL = 0.05


def invert(
    delta_ohm: np.ndarray, sensitivity_pos: np.ndarray | float, sensitivity_neg: np.ndarray | float
) -> np.ndarray:
    """Fold angles (rad) of resistance changes from R0 + offset (ohm), through the per-direction slopes.

    The change's sign says which branch it is on (both slopes share a sign). Shapes broadcast.
    """
    dr = np.asarray(delta_ohm, dtype=np.float64)
    return np.where(dr * np.sign(sensitivity_pos) >= 0.0, dr / sensitivity_pos, dr / sensitivity_neg)


class CalibrationError(OrigamiError):
    """A sweep cannot be fitted, or a calibration database is invalid."""


@dataclass(frozen=True)
class Sweep:
    """A calibration recording: a reference angle and resistances.

    Attributes
    ----------
    t_s : (N,) float64, s
    angle_rad : (N,) float64, rad, from the reference encoder
    resistance_ohm : dict[int, (N,) float64], ohm, one array per sensor channel
    """

    t_s: np.ndarray
    angle_rad: np.ndarray
    resistance_ohm: dict[int, np.ndarray]


@dataclass(frozen=True)
class ChannelCalibration:
    """The fit of one sensor channel: ``R - R0 = offset + s * angle``, with ``s`` the positive- or
    negative-direction sensitivity by the angle's sign.

    Attributes
    ----------
    r0_ohm : mean resistance while unfolded (|angle| < 2 deg)
    sensitivity_ohm_per_rad : slope of a single line through the whole sweep
    sensitivity_pos_ohm_per_rad, sensitivity_neg_ohm_per_rad : slopes for positive (valley) and negative
        (mountain) angles; equal to the single slope unless they differ by more than 5 %
    offset_ohm : intercept of the fit relative to ``r0_ohm``
    residual_rms_ohm : RMS of the fit's residual
    hysteresis_pct : largest gap between the up-sweep and down-sweep fits, in % of full scale (the largest
        change from R0 in the sweep)
    angle_range_rad : (min, max) reference angle of the sweep
    samples : number of samples fitted
    """

    r0_ohm: float
    sensitivity_ohm_per_rad: float
    sensitivity_pos_ohm_per_rad: float
    sensitivity_neg_ohm_per_rad: float
    offset_ohm: float
    residual_rms_ohm: float
    hysteresis_pct: float
    angle_range_rad: tuple[float, float]
    samples: int

    def angle(self, resistance_ohm: np.ndarray | float) -> np.ndarray:
        """Fold angle (rad) of resistances (ohm), inverting the fit: same shape as the input."""
        dr = np.asarray(resistance_ohm, dtype=np.float64) - self.r0_ohm - self.offset_ohm
        return invert(dr, self.sensitivity_pos_ohm_per_rad, self.sensitivity_neg_ohm_per_rad)


def read_sweep_csv(path: str | os.PathLike[str]) -> Sweep:
    """Reads a sweep recording: a CSV with columns ``t_s``, ``angle_rad`` and ``ch<N>`` (ohm) per channel.

    Raises
    ------
    CalibrationError
        Naming the file, line and column of a missing column or a non-numeric value.
    """
    path = Path(path)
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise CalibrationError(f"{path}: empty file") from None
        for need in ("t_s", "angle_rad"):
            if need not in header:
                raise CalibrationError(f"{path}: no {need!r} column (header: {', '.join(header)})")
        channels = {}
        for i, h in enumerate(header):
            if h.startswith("ch"):
                if not h[2:].isdigit():
                    raise CalibrationError(f"{path}: column {h!r} is not ch<N> with N a channel number")
                channels[int(h[2:])] = i
        if not channels:
            raise CalibrationError(f"{path}: no ch<N> resistance columns")
        rows = []
        for line, row in enumerate(reader, start=2):
            if not row:
                continue
            if len(row) != len(header):
                raise CalibrationError(f"{path}:{line}: {len(row)} fields, header has {len(header)}")
            try:
                rows.append([float(x) for x in row])
            except ValueError as e:
                raise CalibrationError(f"{path}:{line}: {e}") from None
    data = np.array(rows, dtype=np.float64).reshape(-1, len(header))
    if not np.isfinite(data).all():
        bad = np.argwhere(~np.isfinite(data))[0]
        raise CalibrationError(f"{path}:{bad[0] + 2}: column {header[bad[1]]!r} is not finite")
    return Sweep(
        t_s=data[:, header.index("t_s")],
        angle_rad=data[:, header.index("angle_rad")],
        resistance_ohm={ch: data[:, i] for ch, i in sorted(channels.items())},
    )


def _line(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope and intercept."""
    a = np.column_stack([x, np.ones_like(x)])
    (slope, intercept), *_ = np.linalg.lstsq(a, y, rcond=None)
    return float(slope), float(intercept)


def fit_channel(angle_rad: np.ndarray, resistance_ohm: np.ndarray) -> ChannelCalibration:
    """Fits one channel's sweep.

    Parameters
    ----------
    angle_rad : (N,) float64, rad, reference angles in recording order (up and down branches)
    resistance_ohm : (N,) float64, ohm

    Raises
    ------
    CalibrationError
        If the sweep has no unfolded samples, too little angle range, or mismatched arrays.
    """
    angle = np.asarray(angle_rad, dtype=np.float64)
    r = np.asarray(resistance_ohm, dtype=np.float64)
    if angle.shape != r.shape or angle.ndim != 1:
        raise CalibrationError(
            f"angle and resistance must be equal-length 1-D arrays, got {angle.shape}, {r.shape}"
        )
    if not (np.isfinite(angle).all() and np.isfinite(r).all()):
        raise CalibrationError("the sweep contains NaN or infinite values")
    flat = np.abs(angle) < FLAT_BAND_RAD
    if flat.sum() < 3:
        raise CalibrationError("the sweep has fewer than 3 samples within 2 deg of flat, so R0 is unknown")
    span = angle.max() - angle.min()
    if span < math.radians(10.0):
        raise CalibrationError(f"the sweep covers only {math.degrees(span):.1f} deg; sweep at least 10 deg")
    r0 = float(r[flat].mean())
    dr = r - r0
    slope, offset = _line(angle, dr)
    if slope == 0.0:
        raise CalibrationError("the resistance does not change with the angle (zero sensitivity)")
    pos, neg = angle > FLAT_BAND_RAD, angle < -FLAT_BAND_RAD
    s_pos = s_neg = slope
    if pos.sum() >= 3 and neg.sum() >= 3:
        # Piecewise line through a common intercept: dr = offset + s+ max(a, 0) + s- min(a, 0).
        a = np.column_stack([np.maximum(angle, 0.0), np.minimum(angle, 0.0), np.ones_like(angle)])
        (p, n, c), *_ = np.linalg.lstsq(a, dr, rcond=None)
        if abs(p - n) > SPLIT_DIRECTIONS_REL * abs(slope):
            s_pos, s_neg, offset = float(p), float(n), float(c)
    model = offset + np.where(angle >= 0.0, s_pos * angle, s_neg * angle)
    residual = float(np.sqrt(np.mean((dr - model) ** 2)))
    # Up and down branches: the direction the reference angle moves.
    moving = np.gradient(angle)
    up, down = moving > 0, moving < 0
    hysteresis = 0.0
    # Full scale: the largest change from R0 the sweep reaches (the output at its largest fold).
    full_scale = float(np.abs(model).max())
    if up.sum() >= 3 and down.sum() >= 3 and full_scale > 0:
        su, cu = _line(angle[up], dr[up])
        sd, cd = _line(angle[down], dr[down])
        lo, hi = max(angle[up].min(), angle[down].min()), min(angle[up].max(), angle[down].max())
        grid = np.linspace(lo, hi, 64)
        hysteresis = float(np.abs((su - sd) * grid + (cu - cd)).max() / full_scale * 100.0)
    return ChannelCalibration(
        r0_ohm=r0,
        sensitivity_ohm_per_rad=slope,
        sensitivity_pos_ohm_per_rad=s_pos,
        sensitivity_neg_ohm_per_rad=s_neg,
        offset_ohm=offset,
        residual_rms_ohm=residual,
        hysteresis_pct=hysteresis,
        angle_range_rad=(float(angle.min()), float(angle.max())),
        samples=int(angle.size),
    )


class CalibrationDB:
    """Calibrations keyed by device and channel, stored as versioned JSON.

    The file is ``{"origami_calibration_version": 1, "devices": {device: {channel: {...fit...}}}}``.
    """

    def __init__(self, devices: dict[str, dict[int, ChannelCalibration]] | None = None) -> None:
        self.devices: dict[str, dict[int, ChannelCalibration]] = devices or {}

    def set(self, device: str, channel: int, cal: ChannelCalibration) -> None:
        """Stores (or replaces) one channel's calibration."""
        self.devices.setdefault(device, {})[int(channel)] = cal

    def get(self, device: str, channel: int) -> ChannelCalibration:
        """One channel's calibration; CalibrationError naming the device and channel if absent."""
        try:
            return self.devices[device][int(channel)]
        except KeyError:
            raise CalibrationError(f"no calibration for device {device!r} channel {channel}") from None

    def angles(self, device: str, channels: np.ndarray, resistance_ohm: np.ndarray) -> np.ndarray:
        """Fold angles from resistances.

        Parameters
        ----------
        channels : (C,) int, the sensor channel of each column
        resistance_ohm : (C,) or (T, C) float64, ohm

        Returns
        -------
        (C,) or (T, C) float64, rad
        """
        r = np.asarray(resistance_ohm, dtype=np.float64)
        chans = [int(c) for c in np.asarray(channels).ravel()]
        if r.shape[-1] != len(chans):
            raise ValueError(f"resistance_ohm has {r.shape[-1]} columns but {len(chans)} channels were given")
        cals = [self.get(device, c) for c in chans]
        fields = ("r0_ohm", "offset_ohm", "sensitivity_pos_ohm_per_rad", "sensitivity_neg_ohm_per_rad")
        r0, off, sp, sn = (np.array([getattr(c, f) for c in cals]) for f in fields)
        return invert(r - r0 - off, sp, sn)

    def to_json(self) -> dict[str, Any]:
        """The database as a JSON-ready dict."""
        return {
            "origami_calibration_version": DB_VERSION,
            "devices": {
                dev: {str(ch): asdict(cal) for ch, cal in sorted(chans.items())}
                for dev, chans in sorted(self.devices.items())
            },
        }

    @classmethod
    def from_json(cls, data: dict[str, Any], *, source: str = "calibration") -> CalibrationDB:
        """Reads a database dict, checking its version and every field."""
        version = data.get("origami_calibration_version") if isinstance(data, dict) else None
        if version != DB_VERSION:
            raise CalibrationError(
                f"{source}: origami_calibration_version is {version!r}; this build reads {DB_VERSION}"
            )
        db = cls()
        names = set(ChannelCalibration.__dataclass_fields__)
        for dev, chans in data.get("devices", {}).items():
            for ch, fields in chans.items():
                where = f"{source}: device {dev!r} channel {ch}"
                if not ch.isdigit():
                    raise CalibrationError(f"{where}: the channel must be a non-negative integer")
                if not isinstance(fields, dict) or set(fields) != names:
                    missing = names - set(fields) if isinstance(fields, dict) else names
                    raise CalibrationError(
                        f"{where}: fields must be {sorted(names)}; missing {sorted(missing)}"
                    )
                fields = dict(fields)
                fields["angle_range_rad"] = tuple(fields["angle_range_rad"])
                db.set(dev, int(ch), ChannelCalibration(**fields))
        return db

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Writes the database as JSON (atomically: a temporary file renamed over the old one)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_json(), indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> CalibrationDB:
        """Reads a database file; a missing file is an empty database."""
        path = Path(path)
        if not path.exists():
            return cls()
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as e:
            raise CalibrationError(f"{path}: invalid JSON at line {e.lineno}: {e.msg}") from None
        return cls.from_json(data, source=str(path))
