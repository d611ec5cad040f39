"""Live 3D view of a folded sheet in meshcat (its bundled three.js: no network needed).

::

    viewer = SheetViewer(pat)                     # starts a local meshcat server (127.0.0.1)
    print(viewer.web_url)                         # open it in a browser
    viewer.show(kin.fold(angles), hinge_values=angles, flagged=clamped, arrived_s=t_arrival)
    print(viewer.format_stats())
    viewer.close()

One frame is one meshcat message (a blocking ZMQ round trip of about 0.24 ms), a ``set_object`` of
``origami/tiles`` holding:

1. one triangle mesh holding every tile, with per-vertex colours.
   Vertices are duplicated per face corner so each tile carries its own colour, and each face corner carries
   its face's normal (flat shading). A tile's colour is the mean |value| of its hinges (``hinge_values``, rad
   by default) mapped through a perceptual colormap over ``[0, value_range]``; tiles with no finite reading
   are grey.
2. as the mesh's child, every hinge axis as one batch of line segments, dark grey, and red for the
   flagged hinges (for example clamped at a limit). Disable with ``show_hinges=False``.

The index arrays (face corners, fan or ear-clipped triangles, tile-hinge incidence) are computed once in
``__init__``; :meth:`SheetViewer.show` is vectorised numpy plus the sends.
"""

from __future__ import annotations

import contextlib
import io
import math
import subprocess
import time
import warnings
from collections import deque
from typing import Any

import numpy as np
import numpy.typing as npt

from origami._core import OrigamiError, Pattern

__all__ = ["SheetViewer", "ViewerError", "colormap"]

_CONNECT_TIMEOUT_MS = 5000

# Control points of a viridis-like colormap (dark blue, teal, green, yellow): low to high fold.
_CMAP_STOPS = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
_CMAP_RGB = np.array(
    [
        [0.267, 0.005, 0.329],
        [0.229, 0.322, 0.546],
        [0.128, 0.567, 0.551],
        [0.369, 0.789, 0.383],
        [0.993, 0.906, 0.144],
    ]
)
_NO_READING_RGB = np.array([0.6, 0.6, 0.6])
_HINGE_RGB = np.array([0.15, 0.15, 0.15])
_FLAGGED_RGB = np.array([1.0, 0.0, 0.0])


class ViewerError(OrigamiError):
    """The meshcat server could not be started or reached, or show() got bad input."""


def colormap(x: npt.ArrayLike) -> np.ndarray:
    """Maps values in [0, 1] (clipped; NaN gives grey) to RGB in [0, 1]: ``(...,)`` to ``(..., 3)``."""
    x = np.asarray(x, dtype=np.float64)
    xc = np.clip(np.nan_to_num(x, nan=0.0), 0.0, 1.0)
    rgb = np.stack([np.interp(xc, _CMAP_STOPS, _CMAP_RGB[:, c]) for c in range(3)], axis=-1)
    rgb[np.isnan(x)] = _NO_READING_RGB
    return rgb


def _import_meshcat() -> Any:
    # meshcat 0.3.2 imports zmq.eventloop.ioloop, which emits a DeprecationWarning on pyzmq >= 17.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, message=r".*zmq\.eventloop\.ioloop")
        import meshcat
        import meshcat.visualizer
        import umsgpack
    return meshcat, umsgpack


def _triangulate(poly2d: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangles (local indices) of a simple polygon: a fan when convex, ear clipping otherwise."""
    n = len(poly2d)
    signed = 0.5 * float(
        np.sum(poly2d[:, 0] * np.roll(poly2d[:, 1], -1) - np.roll(poly2d[:, 0], -1) * poly2d[:, 1])
    )
    orient = 1.0 if signed >= 0 else -1.0
    d1 = np.roll(poly2d, -1, axis=0) - poly2d
    d0 = poly2d - np.roll(poly2d, 1, axis=0)
    turns = orient * (d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0])
    if np.all(turns >= -1e-15):
        return [(0, i, i + 1) for i in range(1, n - 1)]

    def cross(o: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
        return orient * float((a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]))

    idx = list(range(n))
    tris: list[tuple[int, int, int]] = []
    guard = 0
    while len(idx) > 3 and guard < 10 * n * n:
        guard += 1
        m = len(idx)
        for k in range(m):
            a, b, c = idx[k - 1], idx[k], idx[(k + 1) % m]
            pa, pb, pc = poly2d[a], poly2d[b], poly2d[c]
            if cross(pa, pb, pc) <= 0:
                continue
            inside = False
            for j in idx:
                if j in (a, b, c):
                    continue
                p = poly2d[j]
                if cross(pa, pb, p) >= 0 and cross(pb, pc, p) >= 0 and cross(pc, pa, p) >= 0:
                    inside = True
                    break
            if not inside:
                tris.append((a, b, c))
                idx.pop(k)
                break
        else:
            break  # degenerate polygon: fall back to a fan of what is left
    tris += [(idx[0], idx[i], idx[i + 1]) for i in range(1, len(idx) - 1)]
    return tris


class SheetViewer:
    """A meshcat view of one pattern's folded sheet.

    Parameters
    ----------
    pattern : Pattern
    zmq_url : str, optional
        Connect to a running meshcat server (``tcp://127.0.0.1:6000``) instead of starting one. The server
        started by the viewer listens on 127.0.0.1 only and is terminated by :meth:`close`.
    open_browser : bool, default False
        Open the page in the default web browser.
    value_range : float, default pi
        The |hinge value| mapped to the top of the colormap (rad when the values are angles).
    show_hinges : bool, default True
        Draw the hinge axes (flagged ones in red) as a second batched object per frame.
    prefix : str, default "origami"
        The meshcat scene path of the sheet.

    Raises
    ------
    ViewerError
        When the server does not start or does not answer within 5 s.
    """

    def __init__(
        self,
        pattern: Pattern,
        *,
        zmq_url: str | None = None,
        open_browser: bool = False,
        value_range: float = math.pi,
        show_hinges: bool = True,
        prefix: str = "origami",
    ) -> None:
        if not isinstance(pattern, Pattern):
            raise TypeError(f"pattern must be an origami.Pattern, got {type(pattern).__name__}")
        if not (math.isfinite(value_range) and value_range > 0):
            raise ValueError(f"value_range must be a positive finite number, got {value_range!r}")
        self._meshcat, self._umsgpack = _import_meshcat()
        self.pattern = pattern
        self.value_range = float(value_range)
        self.show_hinges = bool(show_hinges)
        self._closed = False
        self._server_proc: subprocess.Popen[bytes] | None = None
        self._precompute(pattern)

        if zmq_url is not None:
            # meshcat's ViewerWindow would connect twice and leak the first socket (a ResourceWarning); ask
            # the server for its web URL on a socket of our own, then build the window with one connection.
            web_url = self._probe(zmq_url)
            window_cls = self._meshcat.visualizer.ViewerWindow
            window = window_cls.__new__(window_cls)
            window.server_proc, window.zmq_url, window.web_url = None, zmq_url, web_url
            window.connect_zmq()
            self._vis = self._meshcat.Visualizer(window=window)
        else:
            quiet = io.StringIO()  # ViewerWindow prints the URL on stdout; we expose it as web_url instead
            try:
                with contextlib.redirect_stdout(quiet):
                    self._vis = self._meshcat.Visualizer()
            except Exception as e:
                raise ViewerError(f"could not start the meshcat server: {e}") from e
        self._window = self._vis.window
        self._server_proc = self._window.server_proc
        sock = self._window.zmq_socket
        sock.setsockopt(self._zmq.RCVTIMEO, _CONNECT_TIMEOUT_MS)
        sock.setsockopt(self._zmq.SNDTIMEO, _CONNECT_TIMEOUT_MS)
        sock.setsockopt(self._zmq.LINGER, 0)
        self.zmq_url: str = self._window.zmq_url
        self.web_url: str = self._window.web_url
        self._tiles_path = self._meshcat.path.Path(("meshcat", prefix, "tiles")).lower()

        # Once, not per frame: centre the flat sheet on the origin and scale it to about 1 scene unit.
        flat = pattern.vertices
        lo, hi = flat.min(axis=0), flat.max(axis=0)
        extent = float(np.max(hi - lo)) or 1.0
        m = np.eye(4, dtype=np.float64)
        m[:3, :3] *= 1.0 / extent
        m[:3, 3] = -0.5 * (lo + hi) / extent
        self._vis[prefix].set_transform(m)  # float64: meshcat 0.3.2's encoder crashes on float32 matrices

        self._reset_stats()
        if open_browser:
            self._vis.open()

    # -- setup ---------------------------------------------------------------------------------------------

    @property
    def _zmq(self) -> Any:
        import zmq

        return zmq

    def _probe(self, zmq_url: str) -> str:
        zmq = self._zmq
        ctx = zmq.Context.instance()
        sock = ctx.socket(zmq.REQ)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.RCVTIMEO, _CONNECT_TIMEOUT_MS)
        sock.setsockopt(zmq.SNDTIMEO, _CONNECT_TIMEOUT_MS)
        try:
            sock.connect(zmq_url)
            sock.send(b"url")
            return sock.recv().decode("utf-8")
        except zmq.ZMQError as e:
            raise ViewerError(f"no meshcat server answers at {zmq_url!r} ({e})") from None
        finally:
            sock.close()

    def _precompute(self, pat: Pattern) -> None:
        faces = pat.faces
        face_tiles = np.asarray(pat.face_tiles, dtype=np.int64)
        flat = pat.vertices
        corner_vertex: list[int] = []
        corner_face: list[int] = []
        tris: list[tuple[int, int, int]] = []
        for f, face in enumerate(faces):
            base = len(corner_vertex)
            corner_vertex += face
            corner_face += [f] * len(face)
            # The flat pattern lies in z = 0, counter-clockwise from +z.
            local = _triangulate(flat[face][:, :2])
            tris += [(base + a, base + b, base + c) for a, b, c in local]
        self._corner_vertex = np.asarray(corner_vertex, dtype=np.int64)  # (K,) pattern vertex of each corner
        self._corner_face = np.asarray(corner_face, dtype=np.int64)  # (K,)
        self._corner_tile = face_tiles[self._corner_face]  # (K,)
        self._triangles = np.asarray(tris, dtype=np.uint32).reshape(-1, 3)  # (M, 3) corner indices
        self._index_bytes = self._triangles.tobytes()
        # Newell normals per face, vectorised: consecutive corner pairs within each face.
        nxt = np.arange(len(corner_vertex)) + 1
        starts = np.cumsum([0] + [len(f) for f in faces[:-1]]) if faces else np.zeros(0, dtype=np.int64)
        ends = starts + np.asarray([len(f) for f in faces], dtype=np.int64) - 1
        nxt[ends] = starts
        self._corner_next = nxt
        self._n_faces = len(faces)

        n_tiles, n_hinges = pat.n_tiles, pat.n_hinges
        inc = np.zeros((n_tiles, n_hinges), dtype=np.float64)
        ht = np.asarray(pat.hinge_tiles, dtype=np.int64).reshape(-1, 2)
        hinge_ids = np.arange(n_hinges)
        inc[ht[:, 0], hinge_ids] = 1.0
        inc[ht[:, 1], hinge_ids] = 1.0
        self._incidence = inc  # (T, H) tile-hinge incidence
        self._axis = np.asarray(pat.hinge_axis_vertices, dtype=np.int64).reshape(-1, 2)  # (H, 2)
        self._n_hinges = n_hinges
        self._n_vertices = pat.n_vertices
        self._line_rgb = np.repeat(np.tile(_HINGE_RGB, (n_hinges, 1)), 2, axis=0)  # (2H, 3)

    # -- per frame -----------------------------------------------------------------------------------------

    def tile_colors(self, hinge_values: npt.ArrayLike | None) -> np.ndarray:
        """``(T, 3)`` RGB per tile: the mean |value| of its hinges over ``value_range``, colour-mapped."""
        n_tiles = self._incidence.shape[0]
        if hinge_values is None:
            return np.tile(_CMAP_RGB[0], (n_tiles, 1))
        v = np.asarray(hinge_values, dtype=np.float64)
        if v.shape != (self._n_hinges,):
            raise ViewerError(f"hinge_values must be ({self._n_hinges},), got {v.shape}")
        finite = np.isfinite(v)
        total = self._incidence @ np.where(finite, np.abs(v), 0.0)
        count = self._incidence @ finite.astype(np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(count > 0, total / np.maximum(count, 1.0), np.nan)
        return colormap(mean / self.value_range)

    def _ext(self, arr: np.ndarray, item_size: int, float32: bool = True) -> dict[str, Any]:
        if float32:
            data = np.ascontiguousarray(arr, dtype=np.float32).tobytes()
            return {
                "itemSize": item_size,
                "type": "Float32Array",
                "array": self._umsgpack.Ext(0x17, data),
                "normalized": False,
            }
        return {
            "itemSize": item_size,
            "type": "Uint32Array",
            "array": self._umsgpack.Ext(0x16, self._index_bytes),
            "normalized": False,
        }

    def _send(self, kind: str, path: str, data: dict[str, Any]) -> None:
        # The same three frames meshcat's ViewerWindow.send sends, through it (so it stays one round trip).
        self._window.send(_Lowered(kind, path, data))

    def _object_message(
        self, obj_type: str, geometry: dict[str, Any], material: dict[str, Any]
    ) -> dict[str, Any]:
        return {
            "metadata": {"version": 4.5, "type": "Object"},
            "geometries": [geometry],
            "materials": [material],
            "object": {
                "uuid": f"{obj_type}-{self._frames}",
                "type": obj_type,
                "geometry": geometry["uuid"],
                "material": material["uuid"],
                "matrix": [1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            },
        }

    def show(
        self,
        coords: npt.ArrayLike,
        *,
        hinge_values: npt.ArrayLike | None = None,
        flagged: npt.ArrayLike | None = None,
        arrived_s: float | None = None,
    ) -> None:
        """Shows one frame in one meshcat message: the tiles' mesh, with the hinge lines as its child.

        Parameters
        ----------
        coords : (V, 3) float64, metres
            Folded vertex coordinates, as from ``Kinematics.fold``.
        hinge_values : (H,) float64, optional
            Per-hinge readings colouring the tiles (fold angles in rad by default; NaN for no reading).
        flagged : (H,) bool, optional
            Hinges to mark in red (for example clamped at a limit).
        arrived_s : float, optional
            ``time.monotonic()`` when the frame's data arrived; the latency to the end of the send is tracked.
        """
        if self._closed:
            raise ViewerError("the viewer is closed")
        t0 = time.monotonic()
        x = np.asarray(coords, dtype=np.float64)
        if x.shape != (self._n_vertices, 3):
            raise ViewerError(f"coords must be ({self._n_vertices}, 3), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ViewerError("coords hold NaN or infinity")
        if flagged is not None:
            fl = np.asarray(flagged).astype(bool, copy=False)
            if fl.shape != (self._n_hinges,):
                raise ViewerError(f"flagged must be ({self._n_hinges},), got {fl.shape}")
        else:
            fl = None
        rgb = self.tile_colors(hinge_values)

        pos = x[self._corner_vertex]  # (K, 3)
        edge_a, edge_b = pos, pos[self._corner_next]
        # Newell's method: the sum over a face's edges of a x b is twice its area normal.
        cr = np.cross(edge_a, edge_b)
        face_n = np.zeros((self._n_faces, 3))
        np.add.at(face_n, self._corner_face, cr)
        face_n /= np.maximum(np.linalg.norm(face_n, axis=1, keepdims=True), 1e-300)
        normals = face_n[self._corner_face]
        colors = rgb[self._corner_tile]

        uid = f"tiles-{self._frames}"
        geometry = {
            "uuid": uid + "-g",
            "type": "BufferGeometry",
            "data": {
                "attributes": {
                    "position": self._ext(pos, 3),
                    "normal": self._ext(normals, 3),
                    "color": self._ext(colors, 3),
                },
                "index": self._ext(self._triangles, 1, float32=False),
            },
        }
        material = {
            "uuid": uid + "-m",
            "type": "MeshLambertMaterial",
            "color": 0xFFFFFF,
            "side": 2,
            "transparent": False,
            "opacity": 1.0,
            "vertexColors": 2,
        }
        message = self._object_message("Mesh", geometry, material)

        if self.show_hinges and self._n_hinges:
            seg = x[self._axis].reshape(-1, 3)  # (2H, 3)
            line_rgb = self._line_rgb
            if fl is not None and fl.any():
                line_rgb = line_rgb.copy()
                line_rgb[np.repeat(fl, 2)] = _FLAGGED_RGB
            uid = f"hinges-{self._frames}"
            geometry = {
                "uuid": uid + "-g",
                "type": "BufferGeometry",
                "data": {"attributes": {"position": self._ext(seg, 3), "color": self._ext(line_rgb, 3)}},
            }
            material = {
                "uuid": uid + "-m",
                "type": "LineBasicMaterial",
                "color": 0xFFFFFF,
                "linewidth": 3.0,
                "vertexColors": 2,
                "transparent": False,
                "opacity": 1.0,
            }
            # The hinge lines ride in the same message, as a child of the tiles' mesh.
            lines = self._object_message("LineSegments", geometry, material)
            message["geometries"] += lines["geometries"]
            message["materials"] += lines["materials"]
            message["object"]["children"] = [lines["object"]]
        self._send("set_object", self._tiles_path, message)

        t1 = time.monotonic()
        self._record(t0, t1, arrived_s)

    # -- statistics ----------------------------------------------------------------------------------------

    def _reset_stats(self) -> None:
        self._frames = 0
        self._frame_sum = 0.0
        self._frame_max = 0.0
        self._first_start: float | None = None
        self._last_end: float | None = None
        self._lat_n = 0
        self._lat_sum = 0.0
        self._lat_max = 0.0
        self._lat_recent: deque[float] = deque(maxlen=10_000)

    def _record(self, t0: float, t1: float, arrived_s: float | None) -> None:
        dt = t1 - t0
        self._frames += 1
        self._frame_sum += dt
        self._frame_max = max(self._frame_max, dt)
        if self._first_start is None:
            self._first_start = t0
        self._last_end = t1
        if arrived_s is not None:
            lat = t1 - float(arrived_s)
            self._lat_n += 1
            self._lat_sum += lat
            self._lat_max = max(self._lat_max, lat)
            self._lat_recent.append(lat)

    def reset_stats(self) -> None:
        """Starts the statistics afresh (for example after a warm-up)."""
        self._reset_stats()

    def stats(self) -> dict[str, float | int | None]:
        """Frame statistics since the start (or :meth:`reset_stats`).

        Returns
        -------
        dict
            ``frames``; ``frame_mean_s``/``frame_max_s``, the time spent in :meth:`show` (compute and send);
            ``fps``, frames over the wall time from the first frame's start to the last one's end;
            ``latency_mean_s``/``latency_p95_s``/``latency_max_s`` from ``arrived_s`` to the end of the send
            (None when no frame gave ``arrived_s``; p95 over the last 10,000 frames).
        """
        n = self._frames
        span = (
            (self._last_end - self._first_start)
            if (self._last_end is not None and self._first_start)
            else 0.0
        )
        lat = np.fromiter(self._lat_recent, dtype=np.float64) if self._lat_recent else None
        return {
            "frames": n,
            "frame_mean_s": self._frame_sum / n if n else None,
            "frame_max_s": self._frame_max if n else None,
            "fps": (n / span) if n and span > 0 else None,
            "latency_frames": self._lat_n,
            "latency_mean_s": self._lat_sum / self._lat_n if self._lat_n else None,
            "latency_p95_s": float(np.percentile(lat, 95)) if lat is not None else None,
            "latency_max_s": self._lat_max if self._lat_n else None,
        }

    def format_stats(self) -> str:
        """One line of :meth:`stats` for people (ms and Hz)."""
        s = self.stats()

        def ms(v: float | int | None) -> str:
            return "n/a" if v is None else f"{1e3 * v:.2f} ms"

        fps = "n/a" if s["fps"] is None else f"{s['fps']:.1f} Hz"
        return (
            f"viewer: {s['frames']} frames, {fps}; "
            f"frame mean {ms(s['frame_mean_s'])}, max {ms(s['frame_max_s'])}; "
            f"latency mean {ms(s['latency_mean_s'])}, p95 {ms(s['latency_p95_s'])}, "
            f"max {ms(s['latency_max_s'])}"
        )

    # -- lifetime ------------------------------------------------------------------------------------------

    @property
    def server_process(self) -> subprocess.Popen[bytes] | None:
        """The meshcat server process this viewer started (None when it connected to one)."""
        return self._server_proc

    def close(self) -> None:
        """Disconnects and terminates the server this viewer started. Never raises; safe to call twice.

        meshcat 0.3.2's ``Visualizer.close()`` raises AttributeError (``ViewerWindow`` has no ``close``), so
        the viewer closes the ZMQ socket itself and terminates the ``server_proc`` Popen that
        ``ViewerWindow`` holds.
        """
        if self._closed:
            return
        self._closed = True
        window = getattr(self, "_window", None)
        if window is not None:
            with contextlib.suppress(Exception):
                window.zmq_socket.close(linger=0)
        proc = self._server_proc
        if proc is not None:
            with contextlib.suppress(Exception):
                if proc.poll() is None:
                    proc.terminate()
                    try:
                        proc.wait(timeout=3)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait(timeout=3)
            for stream in (proc.stdout, proc.stderr, proc.stdin):
                if stream is not None:
                    with contextlib.suppress(Exception):
                        stream.close()

    def __enter__(self) -> SheetViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()


class _Lowered:
    """A pre-lowered meshcat command (what ``ViewerWindow.send`` needs: ``lower()`` with type and path)."""

    __slots__ = ("data",)

    def __init__(self, kind: str, path: str, data: dict[str, Any]) -> None:
        self.data = {"type": kind, "path": path, "object": data}

    def lower(self) -> dict[str, Any]:
        return self.data
