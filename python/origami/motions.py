"""Scripted folding motions of the ``sheet16`` pattern, for the simulated sheet and its tests.

``sheet16`` is a 40 mm x 40 mm square of sixteen triangular tiles around a centre vertex at (20, 20) mm. Its
hinges lie on straight lines across the sheet, and folding every hinge of one straight line by the same angle
is a rigid motion (each interior vertex then sees two collinear folded hinges and flat ones, so every loop
closes exactly). The motions below use only such lines:

========================  =====================================  =============================
line (mm)                 hinges                                 tiles moved
========================  =====================================  =============================
x + y = 60                8, 9                                   the two tiles at corner (40, 40)
x + y = 20                12, 13                                 the two tiles at corner (0, 0)
y = 20                    0, 4                                   eight (half the sheet)
x + y = 40                17, 3, 7, 19                           eight (the other diagonal half)
========================  =====================================  =============================

The paper's W-shape (valley, mountain, valley across the sheet) is exactly rigid here: the three lines
x + y = 20, 40, 60 are parallel, so folding them +a, -a, +a keeps every loop closed. No compromise is needed.

Each :class:`Motion` starts and ends flat and interpolates between key frames with a smooth (cosine) ease, so
a looping simulation has no jumps. Angles are radians, positive for a valley.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["MOTIONS", "N_HINGES", "Motion", "get_motion"]

N_HINGES = 20
"""Hinges of ``sheet16``; every motion returns this many angles."""

_CORNER_NE = (8, 9)
_CORNER_SW = (12, 13)
_HALF_Y20 = (0, 4)
_DIAG_ANTI = (17, 3, 7, 19)


def _direction(groups: dict[tuple[int, ...], float]) -> np.ndarray:
    d = np.zeros(N_HINGES)
    for hinges, sign in groups.items():
        d[list(hinges)] = sign
    return d


@dataclass(frozen=True)
class Motion:
    """A scripted motion: fold angles as a function of time.

    Parameters
    ----------
    name : str
        Key in :data:`MOTIONS`.
    description : str
        What it folds, in words.
    direction : (H,) float64
        Per-hinge factor applied to the scalar profile (0 for hinges that stay flat, +/-1 on folded lines).
    keyframes : sequence of (float, float)
        ``(t_s, amplitude_rad)`` pairs with increasing times from 0; between them the amplitude eases with a
        cosine. The last time is the motion's duration.
    """

    name: str
    description: str
    direction: np.ndarray
    keyframes: Sequence[tuple[float, float]]

    @property
    def duration_s(self) -> float:
        """Length of the motion, s; ``angles`` holds the last key frame afterwards."""
        return float(self.keyframes[-1][0])

    def amplitude(self, t_s: float) -> float:
        """Scalar profile at ``t_s`` (rad), clamped to the first and last key frames."""
        keys = self.keyframes
        if t_s <= keys[0][0]:
            return float(keys[0][1])
        for (t0, a0), (t1, a1) in itertools.pairwise(keys):
            if t_s <= t1:
                u = (t_s - t0) / (t1 - t0) if t1 > t0 else 1.0
                return float(a0 + (a1 - a0) * 0.5 * (1.0 - math.cos(math.pi * u)))
        return float(keys[-1][1])

    def angles(self, t_s: float) -> np.ndarray:
        """``(H,)`` float64 fold angles, rad, at time ``t_s`` (s) from the motion's start."""
        return self.direction * self.amplitude(t_s)


_D90 = math.pi / 2
MOTIONS: dict[str, Motion] = {
    "corner_fold": Motion(
        "corner_fold",
        "the two tiles at corner (40, 40) fold on line x + y = 60 (hinges 8, 9) to +90 deg, then -90 deg",
        _direction({_CORNER_NE: 1.0}),
        ((0.0, 0.0), (1.5, _D90), (3.0, _D90), (4.5, 0.0), (6.0, -_D90), (7.5, -_D90), (9.0, 0.0)),
    ),
    "half_fold": Motion(
        "half_fold",
        "eight tiles (half the sheet) fold on line y = 20 mm (hinges 0, 4) to +90 deg and back",
        _direction({_HALF_Y20: 1.0}),
        ((0.0, 0.0), (2.0, _D90), (4.0, _D90), (6.0, 0.0), (7.0, 0.0)),
    ),
    "w_shape": Motion(
        "w_shape",
        "W-shape: valley on x + y = 20 (hinges 12, 13), mountain on x + y = 40 (17, 3, 7, 19), valley on "
        "x + y = 60 (8, 9), all to 60 deg and back",
        _direction({_CORNER_SW: 1.0, _DIAG_ANTI: -1.0, _CORNER_NE: 1.0}),
        ((0.0, 0.0), (2.0, math.pi / 3), (4.0, math.pi / 3), (6.0, 0.0), (7.0, 0.0)),
    ),
    "corner_180": Motion(
        "corner_180",
        "corner shape: the two tiles at corner (0, 0) fold flat onto the sheet, hinges 12 and 13 at 180 deg",
        _direction({_CORNER_SW: 1.0}),
        ((0.0, 0.0), (2.5, math.pi), (4.5, math.pi), (7.0, 0.0), (8.0, 0.0)),
    ),
}
"""The scripted motions of the paper's experiments, by name."""


def get_motion(name: str) -> Motion:
    """The motion called ``name``; ``KeyError`` lists the known names."""
    try:
        return MOTIONS[name]
    except KeyError:
        raise KeyError(f"unknown motion {name!r}; known: {', '.join(MOTIONS)}") from None
