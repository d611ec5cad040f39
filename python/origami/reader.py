"""Host-side reader of the origami board's serial line protocol, on pyserial.

:class:`SerialReader` opens a port (a device path such as ``/dev/ttyACM0``, a pty, or a pyserial URL such as
``loop://``), reads it in a background thread, cuts the bytes into lines with
:class:`origami.protocol.LineSplitter`, decodes them with :func:`origami.protocol.parse_line` and delivers the
frames, by iteration, :meth:`SerialReader.read_frame` or a callback. Bad lines are skipped and counted by
kind in :attr:`SerialReader.stats`; no byte stream makes it raise. When the port disappears (a USB unplug)
it closes it, counts and reports the disconnect, and reopens the same path with exponential backoff.
Commands go out with :meth:`SerialReader.send_command` (or the helpers built on it), which waits for the
matching reply while frames keep flowing.

Examples
--------
>>> from origami.reader import SerialReader                     # doctest: +SKIP
>>> with SerialReader("/dev/ttyACM0") as reader:                  # doctest: +SKIP
...     print(reader.version(), reader.info())
...     reader.stream(30)
...     for frame in reader:
...         print(frame.seq, frame.resistances_ohm())
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import queue
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass

import serial

from origami import protocol
from origami._core import OrigamiError

__all__ = ["ReaderEvent", "ReaderStats", "SerialReader", "SerialReaderError"]

log = logging.getLogger(__name__)


class SerialReaderError(OrigamiError):
    """A command could not be sent or answered: the port is down, or no reply came in time."""


@dataclass
class ReaderStats:
    """Counters of a :class:`SerialReader`.

    Attributes
    ----------
    bytes : bytes received
    frames, events, replies : valid lines delivered, by type
    partial : lines cut short by a read timeout or the port closing mid-line
    garbage : non-printable bytes, over-long lines, unknown tags
    checksum : missing, malformed or wrong ``*XXXX``
    field_count : wrong number of fields (or a frame whose channel count is not the board's)
    value : a non-canonical number or a value out of range
    gap : frames missing according to the sequence numbers (in frames, not places)
    gaps : places where the sequence skipped
    dropped : frames discarded because the delivery queue was full
    disconnects, reconnects : times the port was lost and opened again
    """

    bytes: int = 0
    frames: int = 0
    events: int = 0
    replies: int = 0
    partial: int = 0
    garbage: int = 0
    checksum: int = 0
    field_count: int = 0
    value: int = 0
    gap: int = 0
    gaps: int = 0
    dropped: int = 0
    disconnects: int = 0
    reconnects: int = 0

    @property
    def bad_lines(self) -> int:
        """Lines skipped, of every kind."""
        return self.partial + self.garbage + self.checksum + self.field_count + self.value

    def as_dict(self) -> dict[str, int]:
        """The counters as a plain dict."""
        return asdict(self)


@dataclass(frozen=True)
class ReaderEvent:
    """Something the reader reports besides frames.

    Attributes
    ----------
    kind : str
        ``"disconnect"`` (the port failed; ``detail`` is the error), ``"reconnect"`` (it opened again),
        or ``"board"`` (a board event, in ``board_event``).
    time_s : float
        ``time.monotonic()`` when it happened, s.
    detail : str
        Human-readable detail.
    board_event : protocol.Event or None
        The board's event for ``kind == "board"``.
    """

    kind: str
    time_s: float
    detail: str = ""
    board_event: protocol.Event | None = None


class SerialReader:
    """Reads frames from an origami board, in a background thread, and sends it commands.

    Safe for one thread consuming frames plus one (or more) threads sending commands.

    Parameters
    ----------
    port : str
        Device path or pyserial URL, reopened by this same name after a disconnect (so give a stable name,
        such as a ``/dev/serial/by-id`` link or :attr:`origami.simdevice.SimulatedSheet.link_path`).
    baudrate : int
        Line rate (115200 by default; a pty ignores it).
    n_channels : int, optional
        Expected channels per frame; other frames count as ``field_count``. :meth:`info` sets it.
    read_timeout_s : float
        Timeout of each read, s.
    partial_timeout_s : float
        Silence after which a half-received line is dropped as ``partial``, s.
    reconnect : bool
        Reopen the port after it fails (else the reader stops).
    backoff_initial_s, backoff_max_s : float
        First and longest wait between reopen attempts, s; the wait doubles after each failure.
    resume_stream : bool
        After a reconnect, send the last ``STREAM`` command again (a board that was unplugged has reset).
    on_frame : callable, optional
        Called with each :class:`origami.protocol.Frame` in the reader thread (exceptions are logged).
    on_event : callable, optional
        Called with each :class:`ReaderEvent` in the reader thread.
    queue_size : int
        Frames held for :meth:`read_frame`; the oldest is dropped (and counted) when full.
    start : bool
        Open the port and start the thread at once (else call :meth:`start`).
    """

    def __init__(
        self,
        port: str,
        *,
        baudrate: int = protocol.BAUD,
        n_channels: int | None = None,
        read_timeout_s: float = 0.02,
        partial_timeout_s: float = 0.2,
        reconnect: bool = True,
        backoff_initial_s: float = 0.02,
        backoff_max_s: float = 1.0,
        resume_stream: bool = True,
        on_frame: Callable[[protocol.Frame], object] | None = None,
        on_event: Callable[[ReaderEvent], object] | None = None,
        queue_size: int = 100_000,
        start: bool = True,
    ) -> None:
        self.port = port
        self.baudrate = baudrate
        self.n_channels = n_channels
        self.read_timeout_s = read_timeout_s
        self.partial_timeout_s = partial_timeout_s
        self.reconnect = reconnect
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.resume_stream = resume_stream
        self.on_frame = on_frame
        self.on_event = on_event
        self.stats = ReaderStats()
        self.tracker = protocol.SequenceTracker()
        self.events: collections.deque[ReaderEvent] = collections.deque(maxlen=1000)
        self._frames: queue.Queue[protocol.Frame] = queue.Queue(maxsize=queue_size)
        self._splitter = protocol.LineSplitter()
        self._serial: serial.SerialBase | None = None
        self._write_lock = threading.Lock()
        self._replies: collections.deque[tuple[int, protocol.Reply]] = collections.deque(maxlen=256)
        self._reply_count = 0
        self._reply_cond = threading.Condition()
        self._stream_command: bytes | None = None
        self.error_replies = 0
        """``ERR`` replies received (to any command, including ones sent with :meth:`write`)."""
        self.last_error_reply: protocol.Reply | None = None
        self._closed = threading.Event()
        self._connected = threading.Event()
        self._thread: threading.Thread | None = None
        if start:
            self.start()

    # -- lifecycle --------------------------------------------------------------------------------------

    def start(self) -> None:
        """Starts the reader thread, which opens the port (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="origami-reader", daemon=True)
            self._thread.start()

    @property
    def connected(self) -> bool:
        """True while the port is open."""
        return self._connected.is_set()

    def wait_connected(self, timeout_s: float) -> bool:
        """Blocks until the port is open or ``timeout_s`` (s) passes; returns whether it is open."""
        return self._connected.wait(timeout_s)

    def close(self) -> None:
        """Stops the thread and closes the port. Idempotent."""
        self._closed.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._close_port()

    def __enter__(self) -> SerialReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- frames ----------------------------------------------------------------------------------------

    def read_frame(self, timeout_s: float | None = None) -> protocol.Frame | None:
        """The next frame, waiting up to ``timeout_s`` (s; None waits until one comes or the reader closes).

        Returns
        -------
        Frame or None
            None when the timeout passed, or the reader is closed and no frame is left.
        """
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            step = 0.05 if deadline is None else max(0.0, min(0.05, deadline - time.monotonic()))
            try:
                return self._frames.get(timeout=step)
            except queue.Empty:
                if self._closed.is_set() or (deadline is not None and time.monotonic() >= deadline):
                    return None

    def __iter__(self) -> Iterator[protocol.Frame]:
        """Yields frames until the reader is closed."""
        while True:
            frame = self.read_frame(None)
            if frame is None:
                return
            yield frame

    def pending(self) -> int:
        """Frames received and not yet read (approximate while the reader thread runs)."""
        return self._frames.qsize()

    def drain(self) -> list[protocol.Frame]:
        """Every frame queued now, without waiting."""
        out = []
        while True:
            try:
                out.append(self._frames.get_nowait())
            except queue.Empty:
                return out

    # -- commands --------------------------------------------------------------------------------------

    def send_command(self, line: bytes, timeout_s: float = 1.0) -> protocol.Reply:
        """Sends one command line (from a ``protocol.cmd_*`` builder) and waits for its reply.

        Frames and events arriving meanwhile are delivered as usual; replies to other commands are skipped.

        Parameters
        ----------
        line : bytes
            The command line, newline included.
        timeout_s : float
            How long to wait for the reply, s.

        Returns
        -------
        protocol.Reply
            The ``OK`` reply.

        Raises
        ------
        origami.protocol.CommandError
            The board answered ``ERR`` (to this command, or ``?`` to a line it could not read).
        SerialReaderError
            The port is not open, the write failed, or no reply came within ``timeout_s``.
        """
        name = bytes(line).split(b"*", 1)[0].split(b",", 1)[0].decode("ascii", "replace")
        deadline = time.monotonic() + timeout_s
        with self._reply_cond:
            marker = self._reply_count
        self.write(line)
        if name == "STREAM":
            self._stream_command = bytes(line)
        elif name == "STOP":
            self._stream_command = None
        with self._reply_cond:
            while True:
                for index, reply in self._replies:
                    if index > marker and reply.command in (name, "?"):
                        return protocol.expect_reply(reply, name)
                left = deadline - time.monotonic()
                if left <= 0:
                    raise SerialReaderError(f"no reply to {name} within {timeout_s} s")
                self._reply_cond.wait(left)

    def write(self, data: bytes) -> None:
        """Writes raw bytes to the port.

        Raises
        ------
        SerialReaderError
            If the port is not open or the write fails.
        """
        with self._write_lock:
            port = self._serial
            if port is None:
                raise SerialReaderError(f"{self.port} is not open")
            try:
                port.write(data)
            except (serial.SerialException, OSError) as e:
                raise SerialReaderError(f"write to {self.port} failed: {e}") from e

    def ping(self, timeout_s: float = 1.0) -> int:
        """``PING``: feeds the heater watchdog; returns the board time, us."""
        return protocol.parse_ping_reply(self.send_command(protocol.cmd_ping(), timeout_s))

    def version(self, timeout_s: float = 1.0) -> protocol.VersionInfo:
        """``VER``: protocol version and firmware name."""
        return protocol.parse_version_reply(self.send_command(protocol.cmd_version(), timeout_s))

    def info(self, timeout_s: float = 1.0) -> protocol.BoardInfo:
        """``INFO``: the board's shape and limits; also sets :attr:`n_channels`."""
        board = protocol.parse_info_reply(self.send_command(protocol.cmd_info(), timeout_s))
        self.n_channels = board.n_channels
        return board

    def stream(self, rate_hz: int, timeout_s: float = 1.0) -> int:
        """``STREAM``: starts streaming at ``rate_hz`` (Hz); returns the rate the board set."""
        return protocol.parse_stream_reply(self.send_command(protocol.cmd_stream(rate_hz), timeout_s))

    def stop(self, timeout_s: float = 1.0) -> None:
        """``STOP``: stops streaming."""
        self.send_command(protocol.cmd_stop(), timeout_s)

    def set_duty(self, channel: int, duty_frac: float, timeout_s: float = 1.0) -> tuple[int, float]:
        """``DUTY``: sets heater ``channel`` to ``duty_frac`` (0..1); returns what the board set."""
        reply = self.send_command(protocol.cmd_set_duty(channel, duty_frac), timeout_s)
        return protocol.parse_duty_reply(reply)

    def all_off(self, timeout_s: float = 1.0) -> None:
        """``OFF``: every heater to 0."""
        self.send_command(protocol.cmd_all_off(), timeout_s)

    def set_watchdog(self, watchdog_s: float, timeout_s: float = 1.0) -> float:
        """``WDT``: sets the heater watchdog timeout (s); returns the timeout the board set, s."""
        return protocol.parse_watchdog_reply(self.send_command(protocol.cmd_watchdog(watchdog_s), timeout_s))

    # -- the reader thread -----------------------------------------------------------------------------

    def _open_port(self) -> serial.SerialBase:
        return serial.serial_for_url(
            self.port, baudrate=self.baudrate, timeout=self.read_timeout_s, write_timeout=1.0
        )

    def _close_port(self) -> None:
        with self._write_lock:
            port, self._serial = self._serial, None
        self._connected.clear()
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass

    def _report(self, kind: str, detail: str = "", board_event: protocol.Event | None = None) -> None:
        event = ReaderEvent(kind, time.monotonic(), detail, board_event)
        self.events.append(event)
        if kind != "board":
            log.warning("%s: %s %s", self.port, kind, detail)
        if self.on_event is not None:
            try:
                self.on_event(event)
            except Exception:
                log.exception("on_event callback failed")

    def _run(self) -> None:
        backoff = self.backoff_initial_s
        first = True
        while not self._closed.is_set():
            if self._serial is None:
                try:
                    port = self._open_port()
                except (serial.SerialException, OSError, ValueError) as e:
                    if not self.reconnect and first:
                        self._report("disconnect", f"open failed: {e}")
                        return
                    self._closed.wait(backoff)
                    backoff = min(2 * backoff, self.backoff_max_s)
                    continue
                backoff = self.backoff_initial_s
                with self._write_lock:
                    self._serial = port
                self._connected.set()
                if not first:
                    self.stats.reconnects += 1
                    self._report("reconnect", f"reopened {self.port}")
                    self._resume()
                first = False
            self._read_once()

    def _resume(self) -> None:
        command = self._stream_command
        try:
            self.write(b"\n")  # flush any half-line the board holds
            if self.resume_stream and command is not None:
                self.write(command)
        except SerialReaderError as e:
            log.warning("resuming %s failed: %s", self.port, e)

    def _read_once(self) -> None:
        port = self._serial
        if port is None:
            return
        try:
            waiting = port.in_waiting
            data = port.read(max(1, min(waiting, 65536)))
        except (serial.SerialException, OSError, TypeError, AttributeError) as e:
            # TypeError/AttributeError: pyserial's fd vanished under a concurrent close().
            if self._closed.is_set():
                return
            self._disconnected(e)
            return
        now = time.monotonic()
        if data:
            self.stats.bytes += len(data)
            self._last_data_s = now
            for line in self._splitter.feed(data):
                self._handle_line(line)
        elif self._splitter.pending and now - getattr(self, "_last_data_s", now) >= self.partial_timeout_s:
            self._handle_line(self._splitter.flush())

    def _disconnected(self, error: BaseException) -> None:
        if self._splitter.pending:
            self._handle_line(self._splitter.flush())
        self._close_port()
        self.tracker.reset()
        self.stats.disconnects += 1
        self._report("disconnect", f"{type(error).__name__}: {error}")
        if not self.reconnect:
            self._closed.set()

    def _handle_line(self, line: bytes) -> None:
        try:
            item = protocol.parse_line(line, n_channels=self.n_channels)
        except protocol.ProtocolError as e:
            setattr(self.stats, e.kind, getattr(self.stats, e.kind) + 1)
            return
        lost = self.tracker.update(item)
        if isinstance(item, protocol.Frame):
            self.stats.frames += 1
            if lost:
                self.stats.gap += lost
                self.stats.gaps += 1
            self._deliver(item)
        elif isinstance(item, protocol.Reply):
            self.stats.replies += 1
            if not item.ok:
                self.error_replies += 1
                self.last_error_reply = item
            with self._reply_cond:
                self._reply_count += 1
                self._replies.append((self._reply_count, item))
                self._reply_cond.notify_all()
        else:
            self.stats.events += 1
            self._report("board", f"{item.name} {','.join(item.fields)}", item)

    def _deliver(self, frame: protocol.Frame) -> None:
        frame = dataclasses.replace(frame, received_s=time.monotonic())
        while True:
            try:
                self._frames.put_nowait(frame)
                break
            except queue.Full:
                try:
                    self._frames.get_nowait()
                    self.stats.dropped += 1
                except queue.Empty:
                    pass
        if self.on_frame is not None:
            try:
                self.on_frame(frame)
            except Exception:
                log.exception("on_frame callback failed")
