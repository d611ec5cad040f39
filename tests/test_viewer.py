"""The meshcat viewer against a real meshcat server (started by the viewer; nothing mocked)."""

from __future__ import annotations

import time
import urllib.parse
import urllib.request

import numpy as np
import pytest

import origami
from origami.viewer import SheetViewer, ViewerError, colormap

# meshcat 0.3.2 imports zmq.eventloop.ioloop, deprecated in pyzmq >= 17 (the viewer filters it too).
pytestmark = pytest.mark.filterwarnings(r"ignore:zmq\.eventloop\.ioloop is deprecated:DeprecationWarning")


@pytest.fixture(scope="module")
def sheet16():
    pat = origami.load_pattern("sheet16")
    return pat, origami.Kinematics(pat)


@pytest.fixture
def viewer(sheet16):
    v = SheetViewer(sheet16[0])
    try:
        yield v
    finally:
        v.close()


def _frames(pat, kin, n):
    """n folded frames of sheet16: every hinge folding through +-100 deg at its own phase."""
    phase = np.linspace(0, np.pi, pat.n_hinges)
    t = np.arange(n)[:, None] / 30.0
    angles = np.radians(100.0) * np.sin(2 * np.pi * 0.5 * t + phase)
    return angles, kin.fold(angles)


def _count_sends(viewer):
    """Wraps the meshcat window's send (the real one still runs) and returns the list it appends to."""
    sent = []
    window = viewer._vis.window
    real = window.send

    def counting(command):
        sent.append(command.lower()["type"])
        return real(command)

    window.send = counting
    return sent


def test_serves_bundled_threejs_locally(viewer):
    url = urllib.parse.urlsplit(viewer.web_url)
    assert url.hostname == "127.0.0.1"
    with urllib.request.urlopen(viewer.web_url, timeout=10) as r:
        page = r.read().decode("utf-8")
    assert "main.min.js" in page
    with urllib.request.urlopen(viewer.web_url + "main.min.js", timeout=10) as r:
        js = r.read()
    assert len(js) > 100_000 and b"MeshCat" in js


def test_show_counts_frames_and_batches_each_frame(viewer, sheet16):
    pat, kin = sheet16
    angles, coords = _frames(pat, kin, 20)
    sent = _count_sends(viewer)
    for k in range(len(coords)):
        before = len(sent)
        flagged = np.abs(angles[k]) > np.radians(90)
        viewer.show(coords[k], hinge_values=angles[k], flagged=flagged, arrived_s=time.monotonic())
        assert len(sent) - before == 1  # one batched update per frame, hinge lines included
    assert set(sent) == {"set_object"}
    s = viewer.stats()
    assert s["frames"] == 20 and s["latency_frames"] == 20
    assert s["frame_mean_s"] > 0 and s["frame_max_s"] >= s["frame_mean_s"]
    assert s["latency_max_s"] >= s["latency_mean_s"] > 0


def test_one_message_per_frame_without_hinge_lines(sheet16):
    pat, kin = sheet16
    _, coords = _frames(pat, kin, 5)
    with SheetViewer(pat, show_hinges=False) as v:
        sent = _count_sends(v)
        for c in coords:
            v.show(c)
        assert sent == ["set_object"] * 5
        assert v.stats()["latency_frames"] == 0 and v.stats()["latency_mean_s"] is None


def test_scene_holds_the_sheet(viewer, sheet16):
    pat, kin = sheet16
    _, coords = _frames(pat, kin, 1)
    viewer.show(coords[0], hinge_values=np.zeros(pat.n_hinges))
    html = viewer._vis.static_html()  # the server's scene tree, as drawing commands
    assert html.count("fetch(") >= 2  # the sheet's transform, and its tiles with their hinge lines


def test_connects_to_a_running_server(viewer, sheet16):
    pat, kin = sheet16
    _, coords = _frames(pat, kin, 3)
    with SheetViewer(pat, zmq_url=viewer.zmq_url) as second:
        assert second.server_process is None and second.web_url == viewer.web_url
        for c in coords:
            second.show(c)
        assert second.stats()["frames"] == 3
    assert viewer.server_process.poll() is None  # closing the client left the server running


def test_close_terminates_the_server_and_never_raises(sheet16):
    v = SheetViewer(sheet16[0])
    proc = v.server_process
    assert proc is not None and proc.poll() is None
    v.close()
    assert proc.poll() is not None
    v.close()
    with pytest.raises(ViewerError, match="closed"):
        v.show(sheet16[0].vertices)


def test_bad_input(viewer, sheet16):
    pat, _ = sheet16
    with pytest.raises(ViewerError, match=r"coords must be \(13, 3\)"):
        viewer.show(np.zeros((12, 3)))
    with pytest.raises(ViewerError, match="NaN"):
        viewer.show(np.full((pat.n_vertices, 3), np.nan))
    with pytest.raises(ViewerError, match="hinge_values"):
        viewer.show(pat.vertices, hinge_values=np.zeros(3))
    with pytest.raises(ViewerError, match="flagged"):
        viewer.show(pat.vertices, flagged=np.zeros(3, bool))
    with pytest.raises(ViewerError, match="no meshcat server"):
        SheetViewer(pat, zmq_url="tcp://127.0.0.1:1")
    assert viewer.stats()["frames"] == 0


def test_tile_colours_follow_hinge_readings(viewer, sheet16):
    pat, _ = sheet16
    values = np.zeros(pat.n_hinges)
    values[0] = np.pi  # only hinge 0 folded: its two tiles are brighter than the rest
    rgb = viewer.tile_colors(values)
    assert rgb.shape == (pat.n_tiles, 3)
    lit = set(pat.hinge_tiles[0].tolist())
    others = [t for t in range(pat.n_tiles) if t not in lit]
    assert all(rgb[t].sum() > rgb[others].sum(axis=1).max() for t in lit)
    grey = viewer.tile_colors(np.full(pat.n_hinges, np.nan))
    np.testing.assert_allclose(grey, 0.6)
    np.testing.assert_allclose(colormap([0.0, 1.0, 2.0])[1], colormap([0.0, 1.0, 2.0])[2])


def test_throughput_300_frames(viewer, sheet16, capsys):
    """Measures (never asserts) the frame rate and latency: the machine is shared."""
    pat, kin = sheet16
    angles = _frames(pat, kin, 300)[0]
    viewer.show(kin.fold(angles[0]))  # warm-up
    viewer.reset_stats()
    for a in angles:
        arrived = time.monotonic()
        coords = kin.fold(a)  # part of the arrival-to-shown path
        viewer.show(coords, hinge_values=a, flagged=np.abs(a) > np.radians(90), arrived_s=arrived)
    s = viewer.stats()
    assert s["frames"] == 300
    with capsys.disabled():
        print(f"\n[sheet16, 300 frames] {viewer.format_stats()}")
