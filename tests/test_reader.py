"""SerialReader on real pseudo-terminals: fuzzed byte streams, and unplug/replug of the simulated sheet."""

from __future__ import annotations

import os
import time
import tty

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from origami import protocol
from origami.reader import SerialReader
from origami.simdevice import SimulatedSheet

N_CH = 4


class _Pty:
    """A pty whose master the test writes into, as a board would."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        self.path = os.ttyname(self.slave)

    def close(self) -> None:
        os.close(self.master)
        os.close(self.slave)


def _wait(predicate, timeout_s: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


def _frame(seq: int, values) -> bytes:
    return protocol.encode_frame(protocol.Frame(seq, seq * 1000, tuple(values)))


values_st = st.lists(st.integers(0, protocol.VALUE_MAX), min_size=N_CH, max_size=N_CH)
segment_st = st.one_of(
    st.tuples(st.just("frame"), values_st, st.integers(0, 3)),  # valid frame, after skipping 0..3 seq
    st.tuples(st.just("checksum"), values_st, st.integers(0, 0xFFFF)),
    st.tuples(st.just("field_count"), st.lists(st.integers(0, 999), min_size=1, max_size=8), st.just(0)),
    st.tuples(st.just("value"), st.sampled_from(["007", "-1", "1e3", " 5", "1000000000", ""]), st.just(0)),
    st.tuples(st.just("garbage"), st.binary(min_size=1, max_size=40), st.just(0)),
    st.tuples(st.just("random"), st.binary(min_size=0, max_size=200), st.just(0)),
    st.tuples(st.just("truncated"), values_st, st.integers(0, 60)),
)


def _build(segments):
    stream = bytearray()
    frames: list[tuple[int, tuple[int, ...]]] = []
    kinds = {"checksum": 0, "field_count": 0, "value": 0, "garbage": 0}
    other_bad = 0
    gap = 0
    seq = 0
    for kind, payload, extra in segments:
        if kind == "frame":
            if frames:
                seq = (seq + 1 + extra) % protocol.SEQ_MODULUS
                gap += extra
            frames.append((seq, tuple(payload)))
            stream += _frame(seq, payload)
        elif kind == "checksum":
            line = _frame(0, payload)
            crc = int(line[-5:-1], 16)
            bad = extra if extra != crc else (crc + 1) % 0x10000
            stream += line[:-5] + b"%04X\n" % bad
            kinds["checksum"] += 1
        elif kind == "field_count":
            n = len(payload) if len(payload) != N_CH else N_CH + 1
            stream += protocol.encode_line("D,1,1," + ",".join(["1"] * n))
            kinds["field_count"] += 1
        elif kind == "value":
            stream += protocol.encode_line(f"D,1,1,{payload},1,1,1")
            kinds["value"] += 1
        elif kind == "garbage":
            stream += b"D,\x00" + payload.replace(b"\n", b"") + b"\n"
            kinds["garbage"] += 1
        elif kind == "random":
            stream += payload.replace(b"\n", b"") + b"\n"
            other_bad += 1
        else:  # a line cut short, then the newline: never a valid line
            line = _frame(0, payload)
            stream += line[: min(extra, len(line) - 2)] + b"\n"
            other_bad += 1
    return bytes(stream), frames, kinds, other_bad, gap


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(segment_st, max_size=25), st.integers(1, 64))
def test_fuzz_stream(segments, chunk):
    stream, frames, kinds, other_bad, gap = _build(segments)
    tail = b"D,9,9,1"  # a half line at the end: partial after the timeout
    pty = _Pty()
    reader = SerialReader(pty.path, n_channels=N_CH, partial_timeout_s=0.05, reconnect=False)
    try:
        assert reader.wait_connected(2.0)
        for i in range(0, len(stream), chunk * 16):
            os.write(pty.master, stream[i : i + chunk * 16])
        os.write(pty.master, tail)
        expected_bad = sum(kinds.values()) + other_bad + 1
        assert _wait(lambda: reader.stats.bad_lines >= expected_bad and reader.stats.frames >= len(frames))
        time.sleep(0.02)
        got = [(f.seq, f.values) for f in reader.drain()]
        assert got == frames
        s = reader.stats
        assert s.bad_lines == expected_bad
        assert s.partial == 1
        for kind, n in kinds.items():
            assert getattr(s, kind) >= n
        assert s.gap == gap
        assert reader._thread is not None and reader._thread.is_alive()
    finally:
        reader.close()
        pty.close()


def test_overlong_line_then_frames():
    pty = _Pty()
    with SerialReader(pty.path, n_channels=N_CH) as reader:
        assert reader.wait_connected(2.0)
        os.write(
            pty.master,
            b"D" * 3000 + b"\n" + _frame(5, [1, 2, 3, 4]) + b"\xff\xfe\n" + _frame(6, [5, 6, 7, 8]),
        )
        assert _wait(lambda: reader.stats.frames == 2)
        assert [f.seq for f in reader.drain()] == [5, 6]
        assert reader.stats.garbage == 2 and reader.stats.gap == 0
    pty.close()


def test_callbacks_and_iterator():
    pty = _Pty()
    seen = []
    with SerialReader(pty.path, n_channels=N_CH, on_frame=seen.append) as reader:
        assert reader.wait_connected(2.0)
        os.write(pty.master, b"".join(_frame(i, [i, i, i, i]) for i in range(5)))
        it = iter(reader)
        assert [next(it).seq for _ in range(5)] == list(range(5))
        assert [f.seq for f in seen] == list(range(5))
    pty.close()


def test_unplug_and_replug_mid_stream():
    with SimulatedSheet(motion="half_fold", seed=2) as sim, SerialReader(sim.link_path) as reader:
        assert reader.wait_connected(2.0)
        reader.info()
        reader.stream(30)
        before = [reader.read_frame(1.0) for _ in range(5)]
        assert all(f is not None for f in before)
        sim.unplug()
        assert _wait(lambda: reader.stats.disconnects == 1, 2.0)
        assert any(e.kind == "disconnect" for e in reader.events)
        assert not reader.connected
        time.sleep(0.2)
        reader.drain()
        sim.replug()
        assert _wait(lambda: reader.stats.reconnects == 1, 3.0)
        after = [reader.read_frame(2.0) for _ in range(10)]
        assert all(f is not None for f in after)
        seqs = [f.seq for f in after]
        assert seqs == list(range(seqs[0], seqs[0] + 10))  # the reset board numbers from 0 again
        assert seqs[0] < 10
        assert reader.version().protocol == 1  # commands work after the reconnect
        assert any(e.kind == "reconnect" for e in reader.events)


def test_send_command_while_port_down():
    with SimulatedSheet(seed=1) as sim, SerialReader(sim.link_path) as reader:
        assert reader.wait_connected(2.0)
        sim.unplug()
        assert _wait(lambda: not reader.connected, 2.0)
        from origami.reader import SerialReaderError

        with pytest.raises(SerialReaderError):
            reader.ping(timeout_s=0.2)
