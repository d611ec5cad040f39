"""Folding programs: the discrete steps a controller plays, in a versioned JSON file a person can read and
edit.

A program comes from the segmenter (:meth:`Program.from_steps`), is edited (:meth:`Program.insert`,
:meth:`Program.delete`, :meth:`Program.move`, :meth:`Program.retime`), validated against its pattern's hinge
limits (:meth:`Program.validate`) and exported as a FOLD ``diagrams`` file (:meth:`Program.to_fold_diagrams`).
The file format (``origami-program`` version 1) is described in ``docs/segmenter.md``. Angles in the file are
degrees, in fields whose names say so; the Python API takes and returns radians where a name does not say
``_deg``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from origami._core import SEGMENT_PRESETS, Kinematics, OrigamiError, Pattern, Step

__all__ = [
    "DEFAULT_TIMEOUT_S",
    "FORMAT",
    "VERSION",
    "Program",
    "ProgramError",
    "ProgramStep",
    "hinge_checksum",
]

FORMAT = "origami-program"
VERSION = 1
DEFAULT_TIMEOUT_S = 30.0
"""Seconds the sequencer may spend on one step before giving up, unless the step says otherwise."""
_DIGITS = 3  # degrees are written rounded to 0.001 deg
_CHECKSUM_TAG = "origami-hinges/1"


class ProgramError(OrigamiError, ValueError):
    """A folding program is invalid. ``path`` is the JSON path of the bad field
    (``"steps[2].targets_deg[1]"``), or None when the problem is not one field's."""

    def __init__(self, message: str, path: str | None = None) -> None:
        super().__init__(f"{path}: {message}" if path else message)
        self.path = path


def hinge_checksum(pattern: Pattern) -> str:
    """``"sha256:"`` + the SHA-256 of the pattern's hinge numbering.

    The hashed text is ``origami-hinges/1``, the hinge count, then one line per hinge with its FOLD edge index
    and that edge's two vertex indices, each line ending in a newline
    (``"origami-hinges/1\\n3\\n0 0 1\\n..."``).
    Two patterns have the same checksum exactly when their hinges are the same edges between the same vertices
    in the same order, so a program's hinge k means the same hinge on both.
    """
    edges = np.asarray(pattern.edges, dtype=np.int64)
    lines = [_CHECKSUM_TAG, str(pattern.n_hinges)]
    for e in np.asarray(pattern.hinge_edges, dtype=np.int64):
        u, v = edges[e]
        lines.append(f"{int(e)} {int(u)} {int(v)}")
    return "sha256:" + hashlib.sha256(("\n".join(lines) + "\n").encode("ascii")).hexdigest()


@dataclass
class ProgramStep:
    """One step of a program.

    Attributes
    ----------
    targets_deg : list of float or None, deg
        One target per hinge; None leaves that hinge as it is.
    moved : list of int
        The hinges this step changes, ascending (informative: the sequencer drives every non-None target).
    tolerance_deg : float, deg
        The step is reached when every hinge is within this of its target...
    settle_s : float, s
        ...for this long.
    timeout_s : float, s
        The sequencer gives up on the step after this.
    demonstrated : dict or None
        Where the step came from: ``t_start_s``, ``t_stable_s``, ``t_end_s`` and ``spread_deg`` (per hinge).
    """

    targets_deg: list[float | None]
    moved: list[int]
    tolerance_deg: float
    settle_s: float
    timeout_s: float = DEFAULT_TIMEOUT_S
    demonstrated: dict[str, Any] | None = None

    def targets_rad(self) -> np.ndarray:
        """(H,) float64, rad: the targets, NaN for None."""
        return np.radians(np.array([np.nan if x is None else x for x in self.targets_deg], dtype=np.float64))

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "targets_deg": [None if x is None else _round(x) for x in self.targets_deg],
            "moved": list(self.moved),
            "tolerance_deg": self.tolerance_deg,
            "settle_s": self.settle_s,
            "timeout_s": self.timeout_s,
        }
        if self.demonstrated is not None:
            d["demonstrated"] = self.demonstrated
        return d


def _round(x: float) -> float:
    return round(float(x), _DIGITS) + 0.0  # + 0.0 turns -0.0 into 0.0


def _deg_list(values: Iterable[float]) -> list[float | None]:
    return [None if math.isnan(v) else _round(math.degrees(v)) for v in values]


@dataclass
class Program:
    """A folding program for one pattern: an ordered list of :class:`ProgramStep`.

    Attributes
    ----------
    pattern_name : str
        The pattern it is for (a bundled name or a path, as given when it was made).
    n_hinges : int
    hinge_checksum : str
        :func:`hinge_checksum` of that pattern.
    steps : list of ProgramStep
    segmenter : dict or None
        The segmenter settings that produced it: ``preset`` (or None), ``trigger_deg``, ``band_deg``,
        ``settle_s``.
    start_deg : list of float or None, or None
        The pose the demonstration started from, deg.
    source : dict
        Free-form provenance (the recording, its sample count and duration).
    controller : dict or None
        Controller settings for playing it (``origami run``, ``docs/control.md``): ``"gains"``, a list with
        one entry per hinge, each null or ``{"kp": ..., "ki": ..., "kd": ...}`` (duty per rad, per rad s,
        s per rad), optionally ``"derivative_tau_s"`` and ``"max_duty"``.
    """

    pattern_name: str
    n_hinges: int
    hinge_checksum: str
    steps: list[ProgramStep] = field(default_factory=list)
    segmenter: dict[str, Any] | None = None
    start_deg: list[float | None] | None = None
    source: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] | None = None

    # ------------------------------------------------------------------------------------------------------
    # From the segmenter
    # ------------------------------------------------------------------------------------------------------

    @classmethod
    def from_steps(
        cls,
        steps: Sequence[Step],
        pattern: Pattern,
        *,
        pattern_name: str,
        trigger: float | None = None,
        band: float | None = None,
        settle: float | None = None,
        preset: str | None = "expert",
        start_rad: Sequence[float] | np.ndarray | None = None,
        tolerance_deg: float | None = None,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        source: dict[str, Any] | None = None,
    ) -> Program:
        """The program of segmented steps.

        Parameters
        ----------
        steps : list of Step
            From :func:`origami.segment` or :class:`origami.Segmenter`.
        pattern : Pattern
            The demonstrated pattern (for the hinge count and checksum).
        pattern_name : str
            How to find the pattern again: a bundled name or a path.
        trigger, band, settle, preset
            The settings the steps were segmented with (rad, rad, s), as for :func:`origami.segment`.
        start_rad : (H,) float64, rad, optional
            The starting pose (``Segmenter.initial``).
        tolerance_deg : float, optional
            Each step's tolerance, deg. Default: the band.

        A set point (or the starting pose) measured less than the band outside a hinge limit is put on the
        limit: the hinge was at its limit and the rest is noise. Farther outside, :meth:`validate` rejects
        it.
        timeout_s : float, default 30
        source : dict, optional
        """
        s = _settings(trigger, band, settle, preset)
        h = pattern.n_hinges
        tol = _round(math.degrees(s["band"])) if tolerance_deg is None else float(tolerance_deg)
        lo, hi = _limits_deg(pattern)
        band_deg = math.degrees(s["band"])

        def onto_limits(values: np.ndarray) -> list[float | None]:
            # A set point measured within the band outside a limit is the limit plus noise: put it on the
            # limit. Anything farther out is left for validate() to reject.
            deg = np.degrees(np.asarray(values, dtype=np.float64))
            near = (deg >= lo - band_deg) & (deg <= hi + band_deg)
            clamped = np.where(near, np.clip(deg, lo, hi), deg)
            return [None if math.isnan(v) else _round(v) for v in clamped]

        out = []
        for k, step in enumerate(steps):
            if step.n_hinges != h:
                raise ProgramError(f"step {k} has {step.n_hinges} hinges, the pattern {h}")
            out.append(
                ProgramStep(
                    targets_deg=onto_limits(step.targets),
                    moved=step.moved_hinges,
                    tolerance_deg=tol,
                    settle_s=s["settle"],
                    timeout_s=float(timeout_s),
                    demonstrated={
                        "t_start_s": round(step.t_start, 4),
                        "t_stable_s": round(step.t_stable, 4),
                        "t_end_s": round(step.t_end, 4),
                        "spread_deg": _deg_list(step.spread),
                    },
                )
            )
        start = None
        if start_rad is not None:
            start = onto_limits(np.asarray(start_rad, dtype=np.float64))
        program = cls(
            pattern_name=pattern_name,
            n_hinges=h,
            hinge_checksum=hinge_checksum(pattern),
            steps=out,
            segmenter={
                "preset": preset if (trigger, band, settle) == (None, None, None) else None,
                "trigger_deg": _round(math.degrees(s["trigger"])),
                "band_deg": _round(math.degrees(s["band"])),
                "settle_s": s["settle"],
            },
            start_deg=start,
            source=dict(source or {}),
        )
        program.check()
        return program

    # ------------------------------------------------------------------------------------------------------
    # Reading and writing
    # ------------------------------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """The JSON document (see ``docs/segmenter.md``)."""
        d: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "pattern": {
                "name": self.pattern_name,
                "n_hinges": self.n_hinges,
                "hinge_checksum": self.hinge_checksum,
            },
            "units": {"angles": "deg", "times": "s"},
            "segmenter": self.segmenter,
            "source": self.source,
            "start_deg": None
            if self.start_deg is None
            else [None if x is None else _round(x) for x in self.start_deg],
            "steps": [s.to_dict() for s in self.steps],
        }
        if self.controller is not None:
            d["controller"] = self.controller
        return d

    def dumps(self) -> str:
        """The file's text: JSON with short arrays and objects on one line, ending in a newline."""
        return _dumps(self.to_dict(), 0) + "\n"

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Checks the program and writes it as JSON to ``path``."""
        self.check()
        path = Path(path)
        path.write_text(self.dumps(), encoding="utf-8")
        return path

    @classmethod
    def from_dict(cls, d: Any) -> Program:
        """A program from its JSON document, with every field checked.

        Raises
        ------
        ProgramError
            Naming the JSON path of the first bad field.
        """
        _need(isinstance(d, dict), "", "a program must be a JSON object")
        _need(d.get("format") == FORMAT, "format", f"must be {FORMAT!r}, found {d.get('format')!r}")
        _need(
            d.get("version") == VERSION,
            "version",
            f"unsupported program version {d.get('version')!r} (this origami reads version {VERSION})",
        )
        pat = _field(d, "pattern", dict, "")
        name = _field(pat, "name", str, "pattern")
        h = _field(pat, "n_hinges", int, "pattern")
        _need(h >= 0, "pattern.n_hinges", f"must be >= 0, found {h}")
        checksum = _field(pat, "hinge_checksum", str, "pattern")
        units = d.get("units", {"angles": "deg", "times": "s"})
        _need(
            units == {"angles": "deg", "times": "s"},
            "units",
            f'must be {{"angles": "deg", "times": "s"}}, found {units!r}',
        )
        segmenter = d.get("segmenter")
        if segmenter is not None:
            _need(isinstance(segmenter, dict), "segmenter", "must be an object or null")
            for key in ("trigger_deg", "band_deg", "settle_s"):
                _positive(_field(segmenter, key, float, "segmenter"), f"segmenter.{key}")
        source = d.get("source", {})
        _need(isinstance(source, dict), "source", "must be an object")
        start = d.get("start_deg")
        if start is not None:
            start = _angles(start, h, "start_deg")
        steps_raw = _field(d, "steps", list, "")
        steps = [_step(s, h, f"steps[{k}]") for k, s in enumerate(steps_raw)]
        controller = d.get("controller")
        if controller is not None:
            _need(isinstance(controller, dict), "controller", "must be an object or null")
            gains = controller.get("gains")
            if gains is not None:
                _need(
                    isinstance(gains, list) and len(gains) == h, "controller.gains", f"must be a list of {h}"
                )
                for k, g in enumerate(gains):
                    if g is None:
                        continue
                    where = f"controller.gains[{k}]"
                    _need(isinstance(g, dict), where, "must be an object or null")
                    for key in ("kp", "ki", "kd"):
                        v = _field(g, key, float, where)
                        _need(v >= 0, f"{where}.{key}", f"must be >= 0, found {v}")
        return cls(
            pattern_name=name,
            n_hinges=h,
            hinge_checksum=checksum,
            steps=steps,
            segmenter=segmenter,
            start_deg=start,
            source=source,
            controller=controller,
        )

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Program:
        """Reads and checks a program file.

        Raises
        ------
        ProgramError
            For invalid JSON (line and column) or a bad field (its JSON path); the message starts with the
            file's path.
        """
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as e:
            raise ProgramError(
                f"{path}: invalid JSON at line {e.lineno}, column {e.colno}: {e.msg}"
            ) from None
        try:
            return cls.from_dict(data)
        except ProgramError as e:
            err = ProgramError(f"{path}: {e}")
            err.path = e.path
            raise err from None

    # ------------------------------------------------------------------------------------------------------
    # Checks
    # ------------------------------------------------------------------------------------------------------

    def check(self) -> None:
        """Checks the program on its own (shapes, numbers, indices), as loading does.

        Raises
        ------
        ProgramError
        """
        try:
            text = self.dumps()
        except ValueError as e:  # NaN or infinity somewhere: JSON cannot hold it
            raise ProgramError(
                f"not representable as JSON ({e}); use None, not NaN, for 'leave as it is'"
            ) from None
        Program.from_dict(json.loads(text))

    def validate(self, pattern: Pattern) -> None:
        """Checks the program against ``pattern``: its hinge count and checksum, and every target (and the
        starting pose) within the hinge's limits (``Pattern.hinge_limits``; +-180 deg where unset).

        Raises
        ------
        ProgramError
            Naming the first bad field.
        """
        self.check()
        _need(
            self.n_hinges == pattern.n_hinges,
            "pattern.n_hinges",
            f"the program is for {self.n_hinges} hinges, the pattern has {pattern.n_hinges}",
        )
        _need(
            self.hinge_checksum == hinge_checksum(pattern),
            "pattern.hinge_checksum",
            f"the program was made for another hinge numbering than this pattern's ({self.pattern_name!r} "
            "at the time); its hinge k may be a different edge here",
        )
        lo, hi = _limits_deg(pattern)
        eps = 0.5 * 10.0**-_DIGITS  # a limit that was rounded when written still counts as inside
        rows = [("start_deg", self.start_deg)] if self.start_deg is not None else []
        rows += [(f"steps[{k}].targets_deg", s.targets_deg) for k, s in enumerate(self.steps)]
        for where, values in rows:
            for j, x in enumerate(values):
                if x is not None and not (lo[j] - eps <= x <= hi[j] + eps):
                    raise ProgramError(
                        f"{x:g} deg is outside hinge {j}'s limits [{lo[j]:g}, {hi[j]:g}] deg", f"{where}[{j}]"
                    )

    # ------------------------------------------------------------------------------------------------------
    # Editing
    # ------------------------------------------------------------------------------------------------------

    def _index(self, index: int, *, end: bool = False) -> int:
        n = len(self.steps) + (1 if end else 0)
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or not 0 <= index < n:
            last = f"0..{n - 1}" if n else "none (the program is empty)"
            raise ProgramError(f"step index {index!r} is out of range: valid indices are {last}")
        return int(index)

    def insert(
        self,
        index: int,
        targets_deg: Sequence[float | None],
        *,
        tolerance_deg: float | None = None,
        settle_s: float | None = None,
        timeout_s: float | None = None,
    ) -> ProgramStep:
        """Inserts a new step before step ``index`` (``len(steps)`` appends) and returns it.

        ``targets_deg`` has one value per hinge, deg, None to leave a hinge as it is. Tolerance, settle and
        timeout default to the neighbouring step's (the segmenter's band and settle time, 30 s, without one).
        """
        i = self._index(index, end=True)
        near = self.steps[i] if i < len(self.steps) else (self.steps[i - 1] if self.steps else None)
        seg = self.segmenter or {}
        step = ProgramStep(
            targets_deg=[None if x is None else float(x) for x in targets_deg],
            moved=[],
            tolerance_deg=float(
                tolerance_deg
                if tolerance_deg is not None
                else near.tolerance_deg
                if near
                else seg.get("band_deg", 1.5)
            ),
            settle_s=float(
                settle_s if settle_s is not None else near.settle_s if near else seg.get("settle_s", 0.5)
            ),
            timeout_s=float(
                timeout_s if timeout_s is not None else near.timeout_s if near else DEFAULT_TIMEOUT_S
            ),
        )
        _angles(step.targets_deg, self.n_hinges, f"steps[{i}].targets_deg")
        self.steps.insert(i, step)
        self._update_moved()
        self.check()
        return step

    def delete(self, index: int) -> ProgramStep:
        """Removes step ``index`` and returns it."""
        step = self.steps.pop(self._index(index))
        self._update_moved()
        return step

    def move(self, index: int, to: int) -> None:
        """Moves step ``index`` so that it becomes step ``to``."""
        step = self.steps.pop(self._index(index))
        self.steps.insert(self._index(to, end=True), step)
        self._update_moved()

    def retime(
        self,
        index: int | None = None,
        *,
        settle_s: float | None = None,
        timeout_s: float | None = None,
        tolerance_deg: float | None = None,
    ) -> None:
        """Sets the settle time, timeout and/or tolerance of step ``index`` (every step for None)."""
        steps = self.steps if index is None else [self.steps[self._index(index)]]
        for s in steps:
            if settle_s is not None:
                s.settle_s = float(settle_s)
            if timeout_s is not None:
                s.timeout_s = float(timeout_s)
            if tolerance_deg is not None:
                s.tolerance_deg = float(tolerance_deg)
        self.check()

    def _update_moved(self) -> None:
        """Recomputes ``moved`` after an edit: a hinge moves in a step when its target differs from the pose
        before it by more than the trigger (the step's tolerance without segmenter settings)."""
        seg = self.segmenter or {}
        pose = self.start_pose_deg()
        for s in self.steps:
            threshold = float(seg.get("trigger_deg", s.tolerance_deg))
            s.moved = [
                j
                for j, x in enumerate(s.targets_deg)
                if x is not None and not (abs(x - pose[j]) <= threshold)  # NaN pose: moved
            ]
            pose = [p if x is None else x for p, x in zip(pose, s.targets_deg, strict=True)]

    # ------------------------------------------------------------------------------------------------------
    # Views
    # ------------------------------------------------------------------------------------------------------

    def start_pose_deg(self) -> list[float]:
        """The pose before step 0, deg: ``start_deg``, NaN where unknown."""
        if self.start_deg is None:
            return [math.nan] * self.n_hinges
        return [math.nan if x is None else x for x in self.start_deg]

    def poses_rad(self) -> np.ndarray:
        """(N, H) float64, rad: the pose after each step, a None target carrying the hinge's previous value
        (``start_deg``, or flat without it)."""
        pose = np.radians(np.nan_to_num(np.array(self.start_pose_deg(), dtype=np.float64), nan=0.0))
        out = np.empty((len(self.steps), self.n_hinges))
        for k, s in enumerate(self.steps):
            t = s.targets_rad()
            pose = np.where(np.isnan(t), pose, t)
            out[k] = pose
        return out

    def table(self) -> str:
        """The steps as a text table: moved hinges, targets (deg, ``-`` for None), tolerance, settle,
        timeout and, when known, the demonstrated time span."""
        seg = self.segmenter
        head = f"program   for {self.pattern_name!r} ({self.n_hinges} hinges), {len(self.steps)} step(s)"
        lines = [head]
        if seg:
            preset = f"preset {seg['preset']}, " if seg.get("preset") else ""
            lines.append(
                f"segmenter {preset}trigger {seg['trigger_deg']:g} deg, band +-{seg['band_deg']:g} deg, "
                f"settle {seg['settle_s']:g} s"
            )
        if self.start_deg is not None:
            lines.append(
                "start     " + " ".join("-" if x is None else f"{x:.1f}" for x in self.start_deg) + " deg"
            )
        hinges = " ".join(f"{'h' + str(j):>7}" for j in range(self.n_hinges))
        lines.append(
            f"{'step':>4}  {'moved':<12} {hinges}  {'tol deg':>7} {'settle s':>8} {'timeout s':>9}  shown at"
        )
        for k, s in enumerate(self.steps):
            moved = ",".join(map(str, s.moved)) or "-"
            targets = " ".join(f"{'-':>7}" if x is None else f"{x:7.1f}" for x in s.targets_deg)
            demo = s.demonstrated or {}
            when = f"{demo['t_start_s']:.2f}-{demo['t_end_s']:.2f} s" if "t_start_s" in demo else ""
            lines.append(
                f"{k:>4}  {moved:<12} {targets}  {s.tolerance_deg:7.2f} {s.settle_s:8.2f} "
                f"{s.timeout_s:9.1f}  {when}"
            )
        return "\n".join(lines)

    def to_fold_diagrams(self, pattern: Pattern, kinematics: Kinematics | None = None) -> dict[str, Any]:
        """The program as a FOLD file of ``file_classes: ["diagrams"]`` with one frame per step.

        ``file_frames[k]`` is step ``k`` folded (``Kinematics.fold`` of :meth:`poses_rad`): a ``foldedForm``
        frame (parent 0, inheriting) with ``vertices_coords`` in the pattern's unit, ``edges_foldAngle`` in
        degrees, a ``frame_title`` and ``frame_origami:step``/``frame_origami:moved``. The top level is the
        pattern's own FOLD data. ``Pattern.from_fold(d, frame=k + 1)`` loads step ``k``.

        Raises
        ------
        ProgramError
            If the program does not validate against ``pattern``.
        """
        self.validate(pattern)
        kin = Kinematics(pattern) if kinematics is None else kinematics
        poses = self.poses_rad()
        coords = kin.fold(poses) if len(poses) else np.zeros((0, pattern.n_vertices, 3))
        coords = np.asarray(coords).reshape(len(poses), pattern.n_vertices, 3) / pattern.unit_scale_m
        fold = pattern.to_fold()
        fold.pop("file_frames", None)
        fold["file_classes"] = ["diagrams"]
        base_deg = np.degrees(np.asarray(pattern.edges_fold_angle, dtype=np.float64))
        hinge_edges = np.asarray(pattern.hinge_edges, dtype=np.int64)
        frames = []
        for k, (pose, step) in enumerate(zip(poses, self.steps, strict=True)):
            deg = base_deg.copy()
            deg[hinge_edges] = np.degrees(pose)
            moved = ", ".join(map(str, step.moved)) or "none"
            frames.append(
                {
                    "frame_title": f"step {k}: hinge(s) {moved}",
                    "frame_classes": ["foldedForm"],
                    "frame_attributes": ["3D"],
                    "frame_parent": 0,
                    "frame_inherit": True,
                    "vertices_coords": coords[k].tolist(),
                    "edges_foldAngle": [None if np.isnan(x) else float(x) for x in deg],
                    "frame_origami:step": k,
                    "frame_origami:moved": list(step.moved),
                }
            )
        fold["file_frames"] = frames
        return fold


# ----------------------------------------------------------------------------------------------------------
# Checking helpers
# ----------------------------------------------------------------------------------------------------------


def _settings(
    trigger: float | None, band: float | None, settle: float | None, preset: str | None
) -> dict[str, float]:
    base = SEGMENT_PRESETS.get(preset, {}) if preset is not None else {}
    if preset is not None and not base:
        raise ProgramError(f"no segmenter preset {preset!r}: the presets are {', '.join(SEGMENT_PRESETS)}")
    out = {}
    for name, given in (("trigger", trigger), ("band", band), ("settle", settle)):
        value = given if given is not None else base.get(name)
        if value is None:
            raise ProgramError(f"{name} is not set: give {name}=..., or a preset")
        out[name] = float(value)
    return out


def _limits_deg(pattern: Pattern) -> tuple[np.ndarray, np.ndarray]:
    """(H,) lower and upper hinge limits, deg: ``Pattern.hinge_limits``, +-180 where unset."""
    limits = np.degrees(np.asarray(pattern.hinge_limits, dtype=np.float64).reshape(-1, 2))
    return np.where(np.isnan(limits[:, 0]), -180.0, limits[:, 0]), np.where(
        np.isnan(limits[:, 1]), 180.0, limits[:, 1]
    )


def _need(ok: bool, path: str, message: str) -> None:
    if not ok:
        raise ProgramError(message, path or None)


def _join(parent: str, key: str) -> str:
    return f"{parent}.{key}" if parent else key


def _field(d: dict[str, Any], key: str, kind: type, parent: str) -> Any:
    path = _join(parent, key)
    _need(key in d, path, "is missing")
    v = d[key]
    if kind is float:
        _need(_is_number(v), path, f"must be a number, found {v!r}")
        return float(v)
    if kind is int:
        _need(isinstance(v, int) and not isinstance(v, bool), path, f"must be an integer, found {v!r}")
        return v
    names = {str: "a string", list: "an array", dict: "an object"}
    _need(isinstance(v, kind), path, f"must be {names[kind]}, found {v!r}")
    return v


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _positive(v: float, path: str) -> None:
    _need(v > 0, path, f"must be > 0, found {v!r}")


def _angles(values: Any, n: int, path: str) -> list[float | None]:
    _need(isinstance(values, list), path, f"must be an array of {n} angles (deg) or nulls")
    _need(len(values) == n, path, f"has {len(values)} values; the pattern has {n} hinges")
    for j, v in enumerate(values):
        _need(v is None or _is_number(v), f"{path}[{j}]", f"must be a number (deg) or null, found {v!r}")
        _need(v is None or -180.0 <= v <= 180.0, f"{path}[{j}]", f"{v!r} deg is outside [-180, 180]")
    return [None if v is None else float(v) for v in values]


def _step(d: Any, n: int, path: str) -> ProgramStep:
    _need(isinstance(d, dict), path, "a step must be an object")
    targets = _angles(_field(d, "targets_deg", list, path), n, f"{path}.targets_deg")
    moved = _field(d, "moved", list, path)
    for j, v in enumerate(moved):
        ok = isinstance(v, int) and not isinstance(v, bool) and 0 <= v < n
        _need(ok, f"{path}.moved[{j}]", f"must be a hinge index in 0..{n - 1}, found {v!r}")
    _need(moved == sorted(set(moved)), f"{path}.moved", "must be distinct hinge indices, ascending")
    tol = _field(d, "tolerance_deg", float, path)
    _positive(tol, f"{path}.tolerance_deg")
    settle = _field(d, "settle_s", float, path)
    _positive(settle, f"{path}.settle_s")
    timeout = _field(d, "timeout_s", float, path)
    _positive(timeout, f"{path}.timeout_s")
    demo = d.get("demonstrated")
    _need(demo is None or isinstance(demo, dict), f"{path}.demonstrated", "must be an object or null")
    return ProgramStep(targets, list(moved), tol, settle, timeout, demo)


def _dumps(obj: Any, indent: int) -> str:
    """JSON with anything that fits in 100 columns on one line, and objects and arrays broken otherwise."""
    flat = json.dumps(obj, allow_nan=False)
    if len(flat) + indent <= 100 or not isinstance(obj, dict | list):
        return flat
    pad = " " * (indent + 2)
    if isinstance(obj, dict):
        items = [f"{pad}{json.dumps(k)}: {_dumps(v, indent + 2)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + " " * indent + "}"
    if all(not isinstance(v, dict | list) for v in obj):
        return flat  # a long row of numbers stays one row
    return "[\n" + ",\n".join(pad + _dumps(v, indent + 2) for v in obj) + "\n" + " " * indent + "]"
