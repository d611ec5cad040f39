"""Interaction mode 1, live: sensor frames from a board to angles, a consistent shape, a view and a record.

:class:`SensorPipeline` turns one frame of resistances into fold angles: the per-channel streaming filter,
the calibration (R - R0 through each channel's fit), clamping to the hinges' limits, and optionally the
consistent reconstruction that uses every sensor. :func:`run_live` drives it from a :class:`SerialReader`
into a :class:`SheetViewer` and a :class:`Recorder`; ``origami reconstruct`` is its command line.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from origami._core import Kinematics, MovingAverage, Pattern
from origami.calibration import CalibrationDB, CalibrationError, invert

__all__ = ["FLAG_CLAMPED", "FLAG_NO_READING", "FrameResult", "SensorPipeline", "run_live"]

#: The hinge's angle was beyond its limits and was clamped to them.
FLAG_CLAMPED = 1
#: The hinge's sensor gave no usable reading (out of range, or no sensor); its last good value was used.
FLAG_NO_READING = 2


@dataclass(frozen=True)
class FrameResult:
    """One processed frame.

    Attributes
    ----------
    raw_ohm, filtered_ohm : (C,) float64, ohm, per sensed hinge (column i is hinge ``hinges[i]``)
    measured_rad : (H,) float64, rad, calibrated and clamped
    angles_rad : (H,) float64, rad, what the shape is built from (consistent if enabled)
    flags : (H,) int, bitwise ``FLAG_*``
    """

    raw_ohm: np.ndarray
    filtered_ohm: np.ndarray
    measured_rad: np.ndarray
    angles_rad: np.ndarray
    flags: np.ndarray


class SensorPipeline:
    """Resistances to fold angles for one pattern and one calibrated device.

    Parameters
    ----------
    pattern : Pattern
        Its ``hinge_sensor`` channels say which board channel each hinge reads.
    calibration : CalibrationDB
    device : str
        The device name the calibrations are stored under.
    window : int, default 20
        Moving-average window, frames (20 at 100 Hz keeps the paper's noise under 5 deg peak to peak).
    consistent : bool, default True
        Project the angles onto the loop-closure constraints (``Kinematics.reconstruct``); False builds
        the shape from the plain BFS tree, as the paper does.
    """

    def __init__(
        self,
        pattern: Pattern,
        calibration: CalibrationDB,
        device: str,
        *,
        window: int = 20,
        consistent: bool = True,
    ) -> None:
        self.pattern = pattern
        self.kinematics = Kinematics(pattern)
        sensor = pattern.hinge_sensor
        self.hinges = np.flatnonzero(sensor >= 0)
        self.channels = sensor[self.hinges]
        if self.hinges.size == 0:
            raise CalibrationError("the pattern has no sensed hinges (edges_origami:sensor)")
        cals = [calibration.get(device, int(c)) for c in self.channels]
        self._r0 = np.array([c.r0_ohm + c.offset_ohm for c in cals])
        self._s_pos = np.array([c.sensitivity_pos_ohm_per_rad for c in cals])
        self._s_neg = np.array([c.sensitivity_neg_ohm_per_rad for c in cals])
        self.filter = MovingAverage(self.hinges.size, window)
        self.consistent = consistent
        limits = pattern.hinge_limits
        self._lo = np.where(np.isnan(limits[:, 0]), -np.pi, limits[:, 0])
        self._hi = np.where(np.isnan(limits[:, 1]), np.pi, limits[:, 1])
        # Hinges with no reading are free in the reconstruction.
        self._weights = np.zeros(pattern.n_hinges)
        self._weights[self.hinges] = 1.0
        self._last_good = self._r0.copy()
        self._previous: np.ndarray | None = None

    def process(self, resistance_ohm: np.ndarray) -> FrameResult:
        """One frame of the board's channels (``(n_board_channels,)`` ohm, NaN where out of range)."""
        board = np.asarray(resistance_ohm, dtype=np.float64)
        if board.ndim != 1 or board.size <= self.channels.max():
            raise ValueError(f"a frame needs at least {self.channels.max() + 1} channels, got {board.shape}")
        raw = board[self.channels]
        flags = np.zeros(self.pattern.n_hinges, dtype=np.int64)
        bad = ~np.isfinite(raw)
        flags[self.hinges[bad]] |= FLAG_NO_READING
        flags[self.pattern.hinge_sensor < 0] |= FLAG_NO_READING
        clean = np.where(bad, self._last_good, raw)
        self._last_good = clean
        filtered = self.filter.process(clean)
        sensed = invert(filtered - self._r0, self._s_pos, self._s_neg)
        measured = np.zeros(self.pattern.n_hinges) if self._previous is None else self._previous.copy()
        measured[self.hinges] = sensed
        clamped = np.clip(measured, self._lo, self._hi)
        flags[clamped != measured] |= FLAG_CLAMPED
        if self.consistent:
            angles = self.kinematics.reconstruct(clamped, weights=self._weights, initial=self._previous)
        else:
            angles = clamped
        self._previous = angles
        return FrameResult(raw, filtered, clamped, angles, flags)


def run_live(
    reader: object,
    pipeline: SensorPipeline,
    *,
    viewer: object | None = None,
    recorder: object | None = None,
    frames: int | None = None,
    timeout_s: float = 5.0,
) -> dict[str, float]:
    """Reads frames until ``frames`` have been shown (or forever), processing, recording and showing each.

    Every frame is processed and recorded before it is shown, so a viewer failure never loses a recorded
    frame. When frames are waiting behind it (a backlog), a frame is not shown, so the view catches up to
    the newest instead of replaying stale shapes. Returns counts (processed, shown) and the latency from a
    frame's arrival off the wire to its view (mean and max, s) over the frames shown.
    """
    processed, shown, latency = 0, 0, []
    start = time.monotonic()
    t0: float | None = None
    while frames is None or processed < frames:
        frame = reader.read_frame(timeout_s)  # type: ignore[attr-defined]
        if frame is None:
            raise TimeoutError(f"no frame from the device within {timeout_s:g} s")
        # Latency counts from when the reader took the frame off the wire, so a backlog shows in it.
        arrived = frame.received_s if frame.received_s is not None else time.monotonic()
        result = pipeline.process(frame.resistances_ohm())
        if t0 is None:
            t0 = arrived
        if recorder is not None:
            recorder.write(  # type: ignore[attr-defined]
                arrived - t0,
                raw_ohm=result.raw_ohm,
                filtered_ohm=result.filtered_ohm,
                angles_rad=result.angles_rad,
                flags=result.flags,
                seq=frame.seq,
            )
        processed += 1
        pending = getattr(reader, "pending", lambda: 0)()
        if viewer is not None and pending == 0:
            coords = pipeline.kinematics.fold(result.angles_rad)
            viewer.show(  # type: ignore[attr-defined]
                coords, hinge_values=result.angles_rad, flagged=result.flags != 0, arrived_s=arrived
            )
            latency.append(time.monotonic() - arrived)
            shown += 1
    elapsed = time.monotonic() - start
    lat = np.array(latency) if latency else np.zeros(1)
    return {
        "frames": processed,
        "shown": shown,
        "fps": processed / elapsed if elapsed > 0 else 0.0,
        "latency_mean_s": float(lat.mean()),
        "latency_max_s": float(lat.max()),
    }
