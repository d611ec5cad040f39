"""origami: a toolkit for robotic origami.

Rigid tiles joined by compliant hinges, read from FOLD files and folded by tile-chain kinematics::

    import origami
    pat = origami.load_pattern("tetra4")                 # a bundled pattern, or a path to a .fold file
    kin = origami.Kinematics(pat, root=0)
    coords = kin.fold(pat.hinge_fold_angles)             # (V, 3) float64, metres

Units are SI and angles radians. A fold angle is 0 when flat, positive for a valley, negative for a mountain.
"""

from origami._core import (
    SEGMENT_PRESETS,
    ControlError,
    FilterError,
    Kinematics,
    KinematicsError,
    Median,
    MovingAverage,
    OnePole,
    OrigamiError,
    OrigamiWarning,
    Pattern,
    PatternError,
    PatternWarning,
    PhysicsError,
    PidBank,
    Segmenter,
    SegmentError,
    Simulation,
    SmaActuators,
    Step,
    __version__,
    get_num_threads,
    segment,
    set_num_threads,
)
from origami.io import bundled_patterns, load_pattern, pattern_path, save_fold, write_obj
from origami.program import Program, ProgramError, ProgramStep

__all__ = [
    "SEGMENT_PRESETS",
    "ControlError",
    "FilterError",
    "Kinematics",
    "KinematicsError",
    "Median",
    "MovingAverage",
    "OnePole",
    "OrigamiError",
    "OrigamiWarning",
    "Pattern",
    "PatternError",
    "PatternWarning",
    "PhysicsError",
    "PidBank",
    "Program",
    "ProgramError",
    "ProgramStep",
    "SegmentError",
    "Segmenter",
    "Simulation",
    "SmaActuators",
    "Step",
    "__version__",
    "bundled_patterns",
    "get_num_threads",
    "load_pattern",
    "pattern_path",
    "save_fold",
    "segment",
    "set_num_threads",
    "write_obj",
]
