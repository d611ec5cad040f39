"""Figures (matplotlib, the ``plot`` extra): a segmented demonstration in the style of the paper's Fig. 13."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from origami._core import Step

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["plot_segmentation"]

TRANSIENT_COLOUR = "#f4a261"
STABLE_COLOUR = "#8ecae6"


def _figure_class() -> type[Figure]:
    try:
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("plots need matplotlib: pip install 'origami[plot]'") from None
    return Figure


def set_point_curves(
    steps: Sequence[Step], start: npt.ArrayLike, t_first: float, t_last: float
) -> tuple[np.ndarray, np.ndarray]:
    """The set points as step functions, for ``plt.step(..., where="post")``.

    Each hinge holds its starting value until the first step's transient starts, then that step's target
    until the next step's transient starts, and so on to ``t_last``.

    Returns
    -------
    times : (N + 2,) float64, s
    values : (N + 2, H) float64, rad
    """
    start = np.asarray(start, dtype=np.float64)
    times = [t_first] + [s.t_start for s in steps] + [t_last]
    values = [start] + [s.targets for s in steps]
    values.append(values[-1])
    return np.array(times), np.array(values)


def plot_segmentation(
    times: npt.ArrayLike,
    angles: npt.ArrayLike,
    steps: Sequence[Step],
    *,
    start: npt.ArrayLike | None = None,
    title: str | None = None,
    hinges: Sequence[int] | None = None,
    path: str | os.PathLike[str] | None = None,
    dpi: int = 120,
) -> Figure:
    """Hinge angles against time with the segmentation, like the paper's Fig. 13.

    Each hinge's recorded angle is a solid line and its set points a dashed step line of the same colour.
    Each step's transient (``t_start`` to ``t_stable``) and stable window (``t_stable`` to ``t_end``) are
    shaded, and the step's number and moved hinges are written along the top.

    Parameters
    ----------
    times : (T,) float64, s
    angles : (T, H) float64, rad
        Drawn in degrees; NaN readings leave gaps.
    steps : list of Step
        From :func:`origami.segment`.
    start : (H,) float64, rad, optional
        The starting pose (``Segmenter.initial``); default the first finite reading of each hinge.
    title : str, optional
    hinges : sequence of int, optional
        Draw only these hinges (default all).
    path : path, optional
        Also save the figure there (the format from the suffix, for example ``.png``).
    dpi : int, default 120

    Returns
    -------
    matplotlib.figure.Figure
        Made without pyplot, so nothing global changes and no window opens.
    """
    t = np.asarray(times, dtype=np.float64)
    a = np.asarray(angles, dtype=np.float64)
    if a.ndim != 2 or t.shape != (a.shape[0],):
        raise ValueError(f"times and angles must be (T,) and (T, H), got {t.shape} and {a.shape}")
    h = a.shape[1]
    shown = list(range(h)) if hinges is None else [int(j) for j in hinges]
    if start is None:
        first = np.argmax(~np.isnan(a), axis=0)
        start = a[first, np.arange(h)]
    t0, t1 = (float(t[0]), float(t[-1])) if len(t) else (0.0, 1.0)

    fig = _figure_class()(figsize=(10, 4.8), dpi=dpi, layout="constrained")
    ax = fig.add_subplot()
    for k, s in enumerate(steps):
        ax.axvspan(
            s.t_start,
            s.t_stable,
            color=TRANSIENT_COLOUR,
            alpha=0.3,
            lw=0,
            label="transient" if k == 0 else None,
        )
        ax.axvspan(
            s.t_stable,
            s.t_end,
            color=STABLE_COLOUR,
            alpha=0.45,
            lw=0,
            label="stable window" if k == 0 else None,
        )
        moved = "+".join(f"h{j}" for j in s.moved_hinges)
        ax.annotate(
            f"{k}: {moved}",
            xy=(0.5 * (s.t_start + s.t_end), 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(0, 3),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=8,
        )
    st, sv = set_point_curves(steps, start, t0, t1)
    colours = [f"C{i % 10}" for i in range(len(shown))]
    for j, c in zip(shown, colours, strict=True):
        ax.plot(t, np.degrees(a[:, j]), color=c, lw=0.9, label=f"hinge {j}")
        ax.step(st, np.degrees(sv[:, j]), where="post", color=c, lw=1.4, ls="--")
    ax.plot([], [], color="0.3", ls="--", lw=1.4, label="set points")
    ax.set_xlim(t0, t1)
    finish_angle_axes(fig, ax, title)
    if path is not None:
        fig.savefig(Path(path))
    return fig


def finish_angle_axes(fig: Any, ax: Any, title: str | None) -> None:
    """Labels, grid, the legend outside on the right and the title of a fold-angle-against-time plot."""
    ax.set_xlabel("time (s)")
    ax.set_ylabel("fold angle (deg)")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    if title:
        fig.suptitle(title, fontsize=10)
