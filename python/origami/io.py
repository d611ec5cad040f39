"""File I/O: reading FOLD patterns (files or bundled names), writing FOLD and OBJ."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from origami._core import Pattern, PatternError

__all__ = ["bundled_patterns", "load_pattern", "pattern_path", "save_fold", "write_obj"]

_PATTERNS = Path(__file__).with_name("patterns")


def bundled_patterns() -> list[str]:
    """Names of the patterns shipped with the package (``origami.load_pattern(name)`` loads them)."""
    return sorted(p.stem for p in _PATTERNS.glob("*.fold"))


def pattern_path(name_or_path: str | os.PathLike[str]) -> Path:
    """The file behind a path or a bundled pattern name (``"sheet16"``, ``"tetra4"``, ...).

    Raises
    ------
    FileNotFoundError
        If it is neither an existing file nor a bundled name.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    bundled = _PATTERNS / f"{path.name.removesuffix('.fold')}.fold"
    if path.parent == Path() and bundled.is_file():
        return bundled
    raise FileNotFoundError(
        f"{os.fspath(name_or_path)!r} is not a file nor a bundled pattern ({', '.join(bundled_patterns())})"
    )


def load_pattern(name_or_path: str | os.PathLike[str], *, frame: int = 0, strict: bool = False) -> Pattern:
    """Reads a FOLD file, or a bundled pattern by name, into a validated :class:`Pattern`.

    Parameters
    ----------
    name_or_path : str or path
        A ``.fold`` file, or the name of a bundled pattern (see :func:`bundled_patterns`).
    frame : int, default 0
        Frame to read: 0 is the top level, k is ``file_frames[k - 1]``.
    strict : bool, default False
        Raise instead of warning when a fold angle's sign contradicts its M/V/F assignment.

    Raises
    ------
    PatternError
        For invalid JSON (with line and column) or invalid FOLD data (naming the element); the message
        starts with the file's path.
    """
    path = pattern_path(name_or_path)
    try:
        with path.open(encoding="utf-8") as f:
            data = json.load(f)
    except json.JSONDecodeError as e:
        raise PatternError(f"{path}: invalid JSON at line {e.lineno}, column {e.colno}: {e.msg}") from None
    except UnicodeDecodeError as e:
        raise PatternError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    try:
        return Pattern.from_fold(data, frame=frame, strict=strict)
    except PatternError as e:
        err = PatternError(f"{path}: {e}")
        err.element, err.index = getattr(e, "element", None), getattr(e, "index", None)
        raise err from None


def _plain(x: Any) -> Any:
    if hasattr(x, "tolist"):
        return x.tolist()
    raise TypeError(f"{type(x).__name__} is not JSON-serialisable")


def save_fold(path: str | os.PathLike[str], fold: dict[str, Any]) -> Path:
    """Writes a FOLD dict as JSON (numpy values allowed, trailing newline).

    Raises
    ------
    ValueError
        If it holds NaN or infinity, which JSON cannot represent.
    """
    path = Path(path)
    text = json.dumps(fold, indent=1, allow_nan=False, default=_plain)
    path.write_text(text + "\n", encoding="utf-8")
    return path


def write_obj(
    path: str | os.PathLike[str],
    vertices: np.ndarray,
    faces: Sequence[Sequence[int]],
    *,
    comment: str | None = None,
) -> Path:
    """Writes a Wavefront OBJ mesh.

    Parameters
    ----------
    vertices : (V, 3) float64
        Coordinates, written as given (metres for origami's own output).
    faces : sequence of vertex index sequences
        Zero-based, counter-clockwise; written one-based as OBJ requires.
    """
    path = Path(path)
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must be (V, 3), got {v.shape}")
    lines = [f"# {comment}"] if comment else []
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return path
