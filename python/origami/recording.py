"""Append-only recordings of sensor frames (JSON Lines), and their export as FOLD animations.

File format (``origami-recording`` version 1), UTF-8 JSON Lines:

- line 1, the header: ``{"format": "origami-recording", "version": 1, "pattern": NAME, "channels": [c0, ...],
  "n_hinges": H, "units": {...}, "created_unix_s": ..., "metadata": {...}}``; ``channels`` are the sensor
  channel numbers of the ``raw_ohm``/``filtered_ohm`` columns, in order;
- then one line per frame: ``{"t_s": ..., "seq": ..., "raw_ohm": [C], "filtered_ohm": [C], "angles_rad": [H],
  "flags": [H]}``. Non-finite numbers (NaN, +-inf) are written as ``null`` and read back as NaN. ``flags``
  are integers, 0 for none; the producer defines the nonzero codes (for example 1 clamped at the lower limit,
  2 at the upper one); ``True`` is written as 1.

Durability: every frame goes to the file in one ``write`` system call on an unbuffered file as it arrives, so
once :meth:`Recorder.write` returns the frame is in the operating system's page cache. A crash, SIGKILL or
Ctrl-C of the process therefore loses at most the frame being written (a truncated last line, which
:func:`read_recording` tolerates and reports). ``os.fsync`` (which protects against an operating-system crash
or power loss, at a cost of milliseconds per call on some disks) runs at most every ``fsync_interval_s``
seconds (default 1.0 s) and on close; ``fsync_interval_s=0`` syncs every frame, ``None`` only on close.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from origami._core import Kinematics, Pattern

__all__ = ["FORMAT", "VERSION", "Recorder", "Recording", "read_recording", "to_fold_animation"]

FORMAT = "origami-recording"
VERSION = 1
UNITS = {"t_s": "s", "raw_ohm": "ohm", "filtered_ohm": "ohm", "angles_rad": "rad", "flags": "code"}


def _floats(name: str, values: npt.ArrayLike | None, n: int) -> list[float | None]:
    if values is None:
        return [None] * n
    a = np.asarray(values, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    return [float(v) if math.isfinite(v) else None for v in a.tolist()]


def _json_safe(value: Any) -> Any:
    """``value`` with numpy types made plain and non-finite floats made None."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_json_safe(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    return value


class Recorder:
    """Writes a recording as frames arrive (see the module docstring for format and durability).

    Parameters
    ----------
    path : path
        The file; it must not exist unless ``overwrite=True``.
    pattern_name : str
        Name or path of the pattern, stored in the header.
    channels : sequence of int
        Sensor channel numbers of the raw and filtered columns.
    n_hinges : int
        Length of ``angles_rad`` and ``flags``.
    fsync_interval_s : float or None, default 1.0
        Seconds between ``os.fsync`` calls (0: every frame; None: only on close).
    metadata : dict, optional
        JSON-serialisable extras for the header (device, calibration file, filter settings, ...).
    overwrite : bool, default False

    Use :meth:`for_pattern` to take ``n_hinges`` and the channels from a :class:`Pattern`.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        pattern_name: str,
        channels: Sequence[int],
        n_hinges: int,
        fsync_interval_s: float | None = 1.0,
        metadata: dict[str, Any] | None = None,
        overwrite: bool = False,
    ) -> None:
        if not isinstance(pattern_name, str):
            raise TypeError(f"pattern_name must be a str, got {type(pattern_name).__name__}")
        chans = [int(c) for c in channels]
        if any(c < 0 for c in chans) or len(set(chans)) != len(chans):
            raise ValueError(f"channels must be distinct non-negative integers, got {chans}")
        if isinstance(n_hinges, bool) or not isinstance(n_hinges, int | np.integer) or n_hinges < 0:
            raise ValueError(f"n_hinges must be a non-negative integer, got {n_hinges!r}")
        if fsync_interval_s is not None and not (fsync_interval_s >= 0 and math.isfinite(fsync_interval_s)):
            raise ValueError(
                f"fsync_interval_s must be None or a finite number >= 0, got {fsync_interval_s!r}"
            )
        self.path = Path(path)
        self.channels = chans
        self.n_hinges = int(n_hinges)
        self.fsync_interval_s = fsync_interval_s
        self.frames_written = 0
        self._next_seq = 0
        header = {
            "format": FORMAT,
            "version": VERSION,
            "pattern": pattern_name,
            "channels": chans,
            "n_hinges": self.n_hinges,
            "units": UNITS,
            "created_unix_s": time.time(),
            "metadata": metadata or {},
        }
        try:
            header_line = json.dumps(header, allow_nan=False) + "\n"
        except (TypeError, ValueError) as e:
            raise ValueError(f"metadata is not JSON-serialisable: {e}") from None
        # Unbuffered: each write() below is one system call, so a frame reaches the OS whole or not at all.
        self._file = open(self.path, "wb" if overwrite else "xb", buffering=0)
        self._last_sync = time.monotonic()
        self._write_bytes(header_line.encode("utf-8"))
        self._maybe_sync(force=True)

    @classmethod
    def for_pattern(
        cls,
        path: str | os.PathLike[str],
        pattern: Pattern,
        pattern_name: str,
        *,
        channels: Sequence[int] | None = None,
        **kwargs: Any,
    ) -> Recorder:
        """A recorder for a pattern: ``n_hinges`` from it, channels (default) its sensed channels, sorted."""
        if channels is None:
            sensors = np.asarray(pattern.hinge_sensor)
            channels = sorted({int(c) for c in sensors if c >= 0})
        return cls(path, pattern_name=pattern_name, channels=channels, n_hinges=pattern.n_hinges, **kwargs)

    def _write_bytes(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = self._file.write(view)
            if n is None:  # pragma: no cover - only for non-blocking files
                continue
            view = view[n:]

    def _maybe_sync(self, *, force: bool = False) -> None:
        now = time.monotonic()
        interval = self.fsync_interval_s
        if force or (interval is not None and now - self._last_sync >= interval):
            os.fsync(self._file.fileno())
            self._last_sync = now

    def write(
        self,
        t_s: float,
        *,
        raw_ohm: npt.ArrayLike,
        filtered_ohm: npt.ArrayLike | None = None,
        angles_rad: npt.ArrayLike | None = None,
        flags: npt.ArrayLike | None = None,
        seq: int | None = None,
        control: dict[str, Any] | None = None,
    ) -> int:
        """Appends one frame and returns its sequence number (default: one more than the last).

        Parameters
        ----------
        t_s : float
            Frame time, s (finite).
        raw_ohm, filtered_ohm : (C,) float64, ohm
            Per channel; ``filtered_ohm`` None writes nulls.
        angles_rad : (H,) float64, rad, optional
        flags : (H,) int or bool, optional (default all 0)
        control : dict, optional
            A closed-loop run's state at this frame (``docs/control.md``), written as the frame's
            ``"control"`` object (JSON-serialisable, non-finite numbers as null).

        Raises
        ------
        ValueError
            For a wrong shape, a non-finite time, or a non-integer flag.
        """
        if self._file.closed:
            raise ValueError(f"the recorder of {self.path} is closed")
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"t_s must be finite, got {t_s!r}")
        if seq is None:
            seq = self._next_seq
        if isinstance(seq, bool) or not isinstance(seq, int | np.integer):
            raise ValueError(f"seq must be an integer, got {seq!r}")
        c, h = len(self.channels), self.n_hinges
        if flags is None:
            flag_list = [0] * h
        else:
            fa = np.asarray(flags)
            if fa.shape != (h,):
                raise ValueError(f"flags must have shape ({h},), got {fa.shape}")
            if fa.dtype != bool and not np.issubdtype(fa.dtype, np.integer):
                raise ValueError(f"flags must be integers or booleans, got dtype {fa.dtype}")
            flag_list = [int(v) for v in fa.tolist()]
        frame = {
            "t_s": t,
            "seq": int(seq),
            "raw_ohm": _floats("raw_ohm", raw_ohm, c),
            "filtered_ohm": _floats("filtered_ohm", filtered_ohm, c),
            "angles_rad": _floats("angles_rad", angles_rad, h),
            "flags": flag_list,
        }
        if control is not None:
            frame["control"] = _json_safe(control)
        line = json.dumps(frame, allow_nan=False, separators=(",", ":")) + "\n"
        self._write_bytes(line.encode("utf-8"))
        self._maybe_sync()
        self.frames_written += 1
        self._next_seq = int(seq) + 1
        return int(seq)

    def close(self) -> None:
        """Syncs and closes the file (safe to call twice)."""
        if not self._file.closed:
            try:
                self._maybe_sync(force=True)
            finally:
                self._file.close()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class Recording:
    """A recording read back: ``N`` frames of ``C`` channels and ``H`` hinges.

    Attributes
    ----------
    header : dict
    t_s : (N,) float64, s
    seq : (N,) int64
    raw_ohm, filtered_ohm : (N, C) float64, ohm (NaN for null)
    angles_rad : (N, H) float64, rad (NaN for null)
    flags : (N, H) int64
    control : list of dict or None
        Each frame's ``"control"`` object (closed-loop runs, ``docs/control.md``), None where absent.
    truncated : bool
        The last line was incomplete (the writer stopped mid-frame) and was left out.
    truncated_line : int or None
        Its 1-based line number.
    """

    header: dict[str, Any]
    t_s: np.ndarray
    seq: np.ndarray
    raw_ohm: np.ndarray
    filtered_ohm: np.ndarray
    angles_rad: np.ndarray
    flags: np.ndarray
    truncated: bool = False
    truncated_line: int | None = None
    path: Path | None = field(default=None, repr=False)
    control: list[dict[str, Any] | None] = field(default_factory=list, repr=False)

    @property
    def channels(self) -> list[int]:
        return list(self.header["channels"])

    @property
    def pattern_name(self) -> str:
        return str(self.header["pattern"])

    def __len__(self) -> int:
        return len(self.t_s)


def _column(rows: list[list[float | None]], n: int, line_nos: list[int], name: str, path: Path) -> np.ndarray:
    for row, ln in zip(rows, line_nos, strict=True):
        if not isinstance(row, list) or len(row) != n:
            raise ValueError(f"{path}:{ln}: {name} must be a list of {n} numbers")
    try:
        # (len(rows), n), not (-1, n): a recording of the virtual robot has no sensor channels (n = 0).
        return np.array([[np.nan if v is None else v for v in r] for r in rows], dtype=np.float64).reshape(
            len(rows), n
        )
    except (TypeError, ValueError):
        raise ValueError(f"{path}: {name} holds a non-numeric value") from None


def read_recording(path: str | os.PathLike[str]) -> Recording:
    """Reads a recording written by :class:`Recorder`.

    An incomplete last line (no trailing newline and not a valid frame, as a killed writer leaves) is
    dropped and reported in ``Recording.truncated``/``truncated_line``. Anything else invalid raises.

    Raises
    ------
    ValueError
        For a missing or foreign header, an unsupported version, or a bad frame line before the last one
        (the message names the file and line).
    """
    path = Path(path)
    data = path.read_bytes()
    lines = data.split(b"\n")
    complete_last = data.endswith(b"\n")
    if complete_last:
        lines = lines[:-1]
    if not lines or not lines[0].strip():
        raise ValueError(f"{path}: empty file, no recording header")
    try:
        header = json.loads(lines[0])
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ValueError(f"{path}:1: the header is not valid JSON") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ValueError(f"{path}:1: not an {FORMAT} file")
    if header.get("version") != VERSION:
        raise ValueError(
            f"{path}:1: unsupported recording version {header.get('version')!r} (reads {VERSION})"
        )
    c, h = len(header["channels"]), int(header["n_hinges"])

    frames: list[dict[str, Any]] = []
    line_nos: list[int] = []
    truncated, truncated_line = False, None
    keys = ("t_s", "seq", "raw_ohm", "filtered_ohm", "angles_rad", "flags")
    for i, raw in enumerate(lines[1:], start=2):
        is_last = i == len(lines)
        try:
            frame = json.loads(raw)
            if not isinstance(frame, dict) or any(k not in frame for k in keys):
                raise ValueError("missing fields")
        except (ValueError, UnicodeDecodeError):
            if is_last and not complete_last:
                truncated, truncated_line = True, i
                break
            raise ValueError(f"{path}:{i}: not a valid frame line") from None
        frames.append(frame)
        line_nos.append(i)

    def ints(name: str, n: int) -> np.ndarray:
        rows = [f[name] for f in frames]
        for row, ln in zip(rows, line_nos, strict=True):
            if not isinstance(row, list) or len(row) != n or not all(isinstance(v, int) for v in row):
                raise ValueError(f"{path}:{ln}: {name} must be a list of {n} integers")
        return np.array(rows, dtype=np.int64).reshape(-1, n)

    t = np.array([np.nan if f["t_s"] is None else f["t_s"] for f in frames], dtype=np.float64)
    seq_vals = [f["seq"] for f in frames]
    for s, ln in zip(seq_vals, line_nos, strict=True):
        if isinstance(s, bool) or not isinstance(s, int):
            raise ValueError(f"{path}:{ln}: seq must be an integer")
    return Recording(
        header=header,
        t_s=t,
        seq=np.array(seq_vals, dtype=np.int64),
        raw_ohm=_column([f["raw_ohm"] for f in frames], c, line_nos, "raw_ohm", path),
        filtered_ohm=_column([f["filtered_ohm"] for f in frames], c, line_nos, "filtered_ohm", path),
        angles_rad=_column([f["angles_rad"] for f in frames], h, line_nos, "angles_rad", path),
        flags=ints("flags", h),
        truncated=truncated,
        truncated_line=truncated_line,
        path=path,
        control=[f.get("control") for f in frames],
    )


def to_fold_animation(
    recording: Recording | str | os.PathLike[str],
    pattern: Pattern,
    kinematics: Kinematics,
    *,
    nan: str = "error",
) -> dict[str, Any]:
    """The recording as a multi-frame FOLD animation, which :func:`origami.io.save_fold` writes.

    The top level is the pattern's own FOLD data (its ``file_frames``, if any, are replaced);
    ``file_frames[k]`` is recorded frame ``k``: ``frame_classes ["foldedForm"]``, ``frame_parent 0``,
    ``frame_inherit true``, ``vertices_coords`` from ``kinematics.fold(angles_rad[k])`` in the pattern's
    unit, ``edges_foldAngle`` in degrees (the recorded angles on hinge edges), and
    ``frame_origami:t_s``/``frame_origami:seq``. So ``Pattern.from_fold(d, frame=k + 1)`` loads recorded
    frame ``k``.

    FOLD frames share vertices between tiles, so a frame's geometry is ``Kinematics.fold``'s (a vertex comes
    from the tile nearest the root). Its measured fold angles equal the recorded ones when those close (as
    from ``Kinematics.reconstruct``); plain-tree angles that contradict loop hinges are kept in
    ``edges_foldAngle``.

    Parameters
    ----------
    recording : Recording or path
    pattern : Pattern
        The recorded pattern, read from its top level (``pattern.frame == 0``).
    kinematics : Kinematics
        Of ``pattern``.
    nan : {"error", "previous", "zero"}, default "error"
        What a NaN angle becomes: an error naming the frame and hinge, the hinge's last finite value (0 before
        any), or 0 (flat).

    Raises
    ------
    ValueError
        When the recording and the pattern disagree on the hinge count, on NaN angles with ``nan="error"``,
        or for a bad ``nan`` choice.
    """
    rec = recording if isinstance(recording, Recording) else read_recording(recording)
    if not isinstance(pattern, Pattern):
        raise TypeError(f"pattern must be an origami.Pattern, got {type(pattern).__name__}")
    if not isinstance(kinematics, Kinematics):
        raise TypeError(f"kinematics must be an origami.Kinematics, got {type(kinematics).__name__}")
    if nan not in ("error", "previous", "zero"):
        raise ValueError(f"nan must be 'error', 'previous' or 'zero', got {nan!r}")
    if pattern.frame != 0:
        raise ValueError(
            f"the pattern must be read from the file's top level (frame 0), not frame {pattern.frame}"
        )
    if kinematics.n_hinges != pattern.n_hinges or kinematics.n_vertices != pattern.n_vertices:
        raise ValueError("kinematics is not of this pattern (hinge or vertex counts differ)")
    h = pattern.n_hinges
    angles = np.array(rec.angles_rad, dtype=np.float64, copy=True)
    if angles.shape[1:] != (h,):
        raise ValueError(f"the recording has {angles.shape[1]} hinges, the pattern {h}")
    bad = np.isnan(angles)
    if bad.any():
        if nan == "error":
            k, j = map(int, np.argwhere(bad)[0])
            raise ValueError(
                f"recorded frame {k} (seq {int(rec.seq[k])}) has no angle for hinge {j}; "
                "pass nan='previous' or nan='zero' to export anyway"
            )
        if nan == "zero":
            angles[bad] = 0.0
        else:
            last = np.zeros(h)
            for k in range(len(angles)):
                row = angles[k]
                row[bad[k]] = last[bad[k]]
                last = row
    coords = kinematics.fold(angles) if len(angles) else np.zeros((0, pattern.n_vertices, 3))
    coords = np.asarray(coords).reshape(len(angles), pattern.n_vertices, 3) / pattern.unit_scale_m

    fold = pattern.to_fold()
    fold.pop("file_frames", None)
    base_deg = np.degrees(np.asarray(pattern.edges_fold_angle, dtype=np.float64))  # (E,), NaN where unset
    hinge_edges = np.asarray(pattern.hinge_edges, dtype=np.int64)
    frames = []
    for k in range(len(angles)):
        deg = base_deg.copy()
        deg[hinge_edges] = np.degrees(angles[k])
        frames.append(
            {
                "frame_title": f"t = {rec.t_s[k]:.3f} s, seq {int(rec.seq[k])}",
                "frame_classes": ["foldedForm"],
                "frame_attributes": ["3D"],
                "frame_parent": 0,
                "frame_inherit": True,
                "vertices_coords": coords[k].tolist(),
                "edges_foldAngle": [None if np.isnan(d) else float(d) for d in deg],
                "frame_origami:t_s": float(rec.t_s[k]),
                "frame_origami:seq": int(rec.seq[k]),
            }
        )
    fold["file_frames"] = frames
    return fold
