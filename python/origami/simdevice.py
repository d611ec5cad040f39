"""A simulated origami board with a sheet attached, on a real pseudo-terminal.

:class:`SimulatedSheet` opens a pty and, in a background thread, behaves like the board of
``docs/protocol.md``: it answers every command (``PING``, ``VER``, ``INFO``, ``DUTY``, ``OFF``, ``STREAM``,
``STOP``, ``WDT``), streams frames with sequence numbers and board timestamps, and runs the heater watchdog.
The sheet follows a scripted motion from :mod:`origami.motions`, read through :class:`SensorModel`, the
paper's strain-gauge model.

A host opens :attr:`SimulatedSheet.port_path` (or the stable :attr:`SimulatedSheet.link_path`) with pyserial
exactly as it would open ``/dev/ttyACM0``.

**Unplug and replug.** :meth:`SimulatedSheet.unplug` closes the pty, so a reader sees read errors as on a USB
unplug, and removes the link. :meth:`SimulatedSheet.replug` opens a new pty (which has a new ``/dev/pts/N``
name) and re-points the link at it, so a reader that opened the link path finds the board again. The board
then starts afresh like a reset one: sequence numbers from 0, streaming stopped, heaters off, a ``BOOT``
event.
"""

from __future__ import annotations

import collections
import math
import os
import select
import tempfile
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from origami import protocol
from origami.calibration import CalibrationDB, ChannelCalibration
from origami.motions import Motion, get_motion

__all__ = ["FRONT_END_MAX_OHM", "FRONT_END_MIN_OHM", "SensorModel", "SimStats", "SimulatedSheet"]

FRONT_END_MIN_OHM = 118.000
"""Bottom of the reference board's front-end range; readings at or below it are sent as ``LO``."""

FRONT_END_MAX_OHM = 122.096
"""Top of the reference board's front-end range; readings at or above it are sent as ``HI``."""

FIRMWARE = "origami-sim/0.1.0"
_MUX_CHANNELS = 16
_TX_RING_BYTES = 1024


class SensorModel:
    """The paper's bend-sensor model, one strain gauge per sensed hinge, scanned through multiplexers.

    Resistance of channel ``c`` on hinge ``h``: ``R = R0_c + S_c * a_h + noise``, where ``a_h`` is the hinge
    angle passed through a play (backlash) operator of width ``hysteresis_frac * full_scale_rad``: on a
    direction change the reading stays put until the angle has moved back through the band, which gives the
    up and down branches a gap of ``hysteresis_frac`` of full scale. Multiplexer settling pulls each reading
    toward the channel scanned just before it on the same multiplexer by ``exp(-settle_us / settle_tau_us)``.
    Values are quantised to milliohms and clipped to the front end's range (``LO`` / ``HI``); channels
    without a gauge read ``HI`` (an open input).

    Parameters
    ----------
    hinge_sensor : (H,) int
        Sensor channel of each hinge, -1 for none (``Pattern.hinge_sensor``).
    n_channels : int, optional
        Channels per frame, a multiple of 16 (default: enough multiplexers for every sensor channel).
    seed : int
        Seed of the random generator (channel spread and noise).
    r0_ohm, r0_spread_ohm : float
        Nominal unfolded resistance and the half-width of its uniform spread between channels.
    sensitivity_ohm_per_rad, sensitivity_spread_frac : float
        Nominal sensitivity (0.344 ohm/rad is about 6 mOhm/deg) and its relative uniform spread.
    noise_ohm : float
        Standard deviation of the white noise (12 mOhm in the paper).
    hysteresis_frac, full_scale_rad : float
        Hysteresis as a fraction of the full-scale angle span (9 % of 90 deg by default).
    settle_us, settle_tau_us : float
        Settling time before each conversion and the front end's time constant.
    """

    def __init__(
        self,
        hinge_sensor: np.ndarray,
        *,
        n_channels: int | None = None,
        seed: int = 0,
        r0_ohm: float = 120.0,
        r0_spread_ohm: float = 0.5,
        sensitivity_ohm_per_rad: float = 0.344,
        sensitivity_spread_frac: float = 0.03,
        noise_ohm: float = 0.012,
        hysteresis_frac: float = 0.09,
        full_scale_rad: float = math.pi / 2,
        settle_us: float = 50.0,
        settle_tau_us: float = 8.0,
    ) -> None:
        self.hinge_sensor = np.asarray(hinge_sensor, dtype=np.int64)
        top = int(self.hinge_sensor.max(initial=-1)) + 1
        if n_channels is None:
            n_channels = max(1, math.ceil(top / _MUX_CHANNELS)) * _MUX_CHANNELS
        if n_channels < top or n_channels % _MUX_CHANNELS or n_channels > protocol.MAX_CHANNELS:
            raise ValueError(f"n_channels must be a multiple of 16 from {top} to 64, got {n_channels}")
        self.n_channels = n_channels
        self.rng = np.random.default_rng(seed)
        self.channel_hinge = np.full(n_channels, -1, dtype=np.int64)
        for h, ch in enumerate(self.hinge_sensor):
            if ch >= 0:
                self.channel_hinge[ch] = h
        self.connected = self.channel_hinge >= 0
        self.r0_ohm = r0_ohm + self.rng.uniform(-r0_spread_ohm, r0_spread_ohm, n_channels)
        self.sensitivity_ohm_per_rad = sensitivity_ohm_per_rad * (
            1.0 + self.rng.uniform(-sensitivity_spread_frac, sensitivity_spread_frac, n_channels)
        )
        self.noise_ohm = float(noise_ohm)
        self.play_width_rad = float(hysteresis_frac * full_scale_rad)
        self.settle_frac = math.exp(-settle_us / settle_tau_us) if settle_tau_us > 0 else 0.0
        self.settle_us = float(settle_us)
        self._play: np.ndarray | None = None
        self._last_analog = np.where(self.connected, self.r0_ohm, FRONT_END_MAX_OHM)

    def scan(self, angles_rad: np.ndarray) -> np.ndarray:
        """One scan at the given true hinge angles.

        Parameters
        ----------
        angles_rad : (H,) float64, rad

        Returns
        -------
        (n_channels,) int64
            Values in milliohms as the protocol encodes them, ``protocol.UNDER_RANGE`` /
            ``protocol.OVER_RANGE`` at the rails.
        """
        angles = np.asarray(angles_rad, dtype=np.float64)
        if self._play is None:
            self._play = angles.copy()
        half = 0.5 * self.play_width_rad
        self._play = np.clip(self._play, angles - half, angles + half)
        analog = np.full(self.n_channels, FRONT_END_MAX_OHM)
        hinge = self.channel_hinge[self.connected]
        analog[self.connected] = (
            self.r0_ohm[self.connected]
            + self.sensitivity_ohm_per_rad[self.connected] * self._play[hinge]
            + self.rng.normal(0.0, self.noise_ohm, hinge.size)
        )
        # Scan order: select 0..15, all muxes together. The channel before (mux, s) on its mux is (mux, s-1),
        # and before select 0 comes select 15 of the previous scan.
        by_mux = analog.reshape(-1, _MUX_CHANNELS)
        before = np.empty_like(by_mux)
        before[:, 1:] = by_mux[:, :-1]
        before[:, 0] = self._last_analog.reshape(-1, _MUX_CHANNELS)[:, -1]
        measured = (by_mux + self.settle_frac * (before - by_mux)).reshape(-1)
        self._last_analog = analog
        values = np.rint(measured * 1000.0).astype(np.int64)
        values[measured <= FRONT_END_MIN_OHM] = protocol.UNDER_RANGE
        values[measured >= FRONT_END_MAX_OHM] = protocol.OVER_RANGE
        values[~self.connected] = protocol.OVER_RANGE
        return values

    def ideal_resistance_ohm(self, angles_rad: np.ndarray) -> np.ndarray:
        """``(n_channels,)`` float64, ohm: ``R0 + S * angle`` without noise, hysteresis or settling (NaN
        for channels without a gauge)."""
        angles = np.asarray(angles_rad, dtype=np.float64)
        out = np.full(self.n_channels, np.nan)
        hinge = self.channel_hinge[self.connected]
        out[self.connected] = (
            self.r0_ohm[self.connected] + self.sensitivity_ohm_per_rad[self.connected] * angles[hinge]
        )
        return out


@dataclass
class SimStats:
    """Counters of a :class:`SimulatedSheet`.

    Attributes
    ----------
    frames_sent, frames_dropped : frames written, and frames numbered but dropped (transmit buffer full)
    commands, errors : command lines answered ``OK`` and ``ERR``
    watchdog_trips : times the heater watchdog turned the heaters off
    unplugs : times :meth:`SimulatedSheet.unplug` was called
    """

    frames_sent: int = 0
    frames_dropped: int = 0
    commands: int = 0
    errors: int = 0
    watchdog_trips: int = 0
    unplugs: int = 0
    by_command: dict[str, int] = field(default_factory=dict)


class SimulatedSheet:
    """A simulated board with a sheet attached, served on a pseudo-terminal by a background thread.

    Parameters
    ----------
    pattern : str
        Pattern name or path for :func:`origami.load_pattern` (default ``"sheet16"``).
    motion : str or Motion
        Scripted motion, a key of :data:`origami.motions.MOTIONS`; it loops.
    seed : int
        Seed of the sensor model's random generator.
    link_path : str or path, optional
        Where to keep a symlink to the current pty (default: ``board`` in a fresh temporary directory).
    n_heaters : int
        Heater channels the board reports (1..12).
    max_rate_hz : int
        Highest ``STREAM`` rate accepted.
    time_scale : float
        Motion seconds per wall-clock second (1 is real time).
    watchdog_s : float
        Initial heater watchdog timeout, s.
    autostream_hz : int
        Stream at this rate from power-up (and after a replug) without waiting for ``STREAM``; 0 (the
        default) behaves like the reference board, which streams only when told.
    start : bool
        Start the thread at once (else call :meth:`start`).
    **model
        Keyword arguments of :class:`SensorModel` (noise, hysteresis, spread, settling, ``n_channels``).

    Attributes
    ----------
    model : SensorModel
        The sensor model, with the true per-channel ``r0_ohm`` and ``sensitivity_ohm_per_rad``.
    true_angles : dict[int, numpy.ndarray]
        ``seq -> (H,)`` true angles (rad) of each frame sent since the last (re)plug (the last 100 000).
    stats : SimStats
    """

    def __init__(
        self,
        pattern: str = "sheet16",
        motion: str | Motion = "corner_fold",
        *,
        seed: int = 0,
        link_path: str | os.PathLike[str] | None = None,
        n_heaters: int = 12,
        max_rate_hz: int = 46,
        time_scale: float = 1.0,
        watchdog_s: float = protocol.WATCHDOG_DEFAULT_S,
        autostream_hz: int = 0,
        start: bool = True,
        **model: float,
    ) -> None:
        from origami.io import load_pattern

        self.pattern = load_pattern(pattern)
        self.motion = get_motion(motion) if isinstance(motion, str) else motion
        self.model = SensorModel(self.pattern.hinge_sensor, seed=seed, **model)  # type: ignore[arg-type]
        self.n_heaters = int(n_heaters)
        self.max_rate_hz = int(max_rate_hz)
        self.time_scale = float(time_scale)
        self._default_watchdog_ms = round(watchdog_s * 1e3)
        self.autostream_hz = int(autostream_hz)
        self.stats = SimStats()
        self.true_angles: dict[int, np.ndarray] = {}
        self._true_order: collections.deque[int] = collections.deque()
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._tmpdir: tempfile.TemporaryDirectory[str] | None = None
        if link_path is None:
            self._tmpdir = tempfile.TemporaryDirectory(prefix="origami-sim-")
            link_path = Path(self._tmpdir.name) / "board"
        self.link_path = str(link_path)
        self._t0 = time.monotonic()
        self._master: int | None = None
        self._slave: int | None = None
        self.port_path = ""
        self._open_pty()
        if start:
            self.start()

    # -- board state ----------------------------------------------------------------------------------

    def _reset_board(self) -> None:
        self._seq = 0
        self._rate_hz = 0
        self._next_frame_s = 0.0
        self._watchdog_ms = self._default_watchdog_ms
        self._duty = [0] * self.n_heaters
        self._last_valid_s = time.monotonic()
        self._rx = protocol.LineSplitter()
        self._tx = bytearray()
        if self.autostream_hz:
            self._rate_hz = min(self.autostream_hz, self.max_rate_hz)
            self._next_frame_s = time.monotonic()
        self.true_angles.clear()
        self._true_order.clear()

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line discipline: bytes pass as they are
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.port_path = os.ttyname(slave)
        tmp = f"{self.link_path}.{os.getpid()}.tmp"
        if os.path.lexists(tmp):
            os.unlink(tmp)
        os.symlink(self.port_path, tmp)
        os.replace(tmp, self.link_path)
        self._reset_board()
        self._tx += protocol.encode_event(protocol.boot_event(self.board_time_us(), "power"))

    def _close_pty(self) -> None:
        for fd in (self._master, self._slave):
            if fd is not None:
                os.close(fd)
        self._master = self._slave = None
        if os.path.lexists(self.link_path):
            os.unlink(self.link_path)

    def board_time_us(self) -> int:
        """Board clock, microseconds since the simulation started, modulo 2**32."""
        return int((time.monotonic() - self._t0) * 1e6) % protocol.TIME_MODULUS

    def motion_time_s(self) -> float:
        """Time into the looping motion, s."""
        return ((time.monotonic() - self._t0) * self.time_scale) % self.motion.duration_s

    @property
    def duty_permille(self) -> tuple[int, ...]:
        """Current heater duties, per-mille, one per heater."""
        with self._lock:
            return tuple(self._duty)

    @property
    def rate_hz(self) -> int:
        """Current stream rate, Hz (0 when not streaming)."""
        return self._rate_hz

    @property
    def plugged(self) -> bool:
        """True while the pty is open."""
        return self._master is not None

    # -- lifecycle --------------------------------------------------------------------------------------

    def start(self) -> None:
        """Starts the board thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="origami-sim", daemon=True)
            self._thread.start()

    def unplug(self) -> None:
        """Simulates a USB unplug: closes the pty (readers get errors) and removes the link."""
        with self._lock:
            if self._master is not None:
                self._close_pty()
                self.stats.unplugs += 1

    def replug(self) -> None:
        """Simulates plugging the board back in: a new pty (new ``port_path``), the link re-pointed to it,
        and a freshly reset board."""
        with self._lock:
            if self._master is None:
                self._open_pty()

    def true_calibration(self, device: str = "sim") -> CalibrationDB:
        """The simulated gauges' true R0 and sensitivity, as a calibration database under ``device``: what
        a perfect calibration of this sheet would find (no offset, no hysteresis)."""
        db = CalibrationDB()
        for ch in (int(c) for c in self.pattern.hinge_sensor if c >= 0):
            s = float(self.model.sensitivity_ohm_per_rad[ch])
            r0 = float(self.model.r0_ohm[ch])
            db.set(device, ch, ChannelCalibration(r0, s, s, s, 0.0, 0.0, 0.0, (-math.pi, math.pi), 0))
        return db

    def close(self) -> None:
        """Stops the thread and closes the pty and the link."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._lock:
            self._close_pty()
        if self._tmpdir is not None:
            self._tmpdir.cleanup()
            self._tmpdir = None

    def __enter__(self) -> SimulatedSheet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the board loop -------------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                plugged = self._master is not None
                if plugged:
                    self._step()
                else:
                    self._unplugged()
            if not plugged:
                self._stop.wait(0.005)
            else:
                time.sleep(0)  # let a thread waiting for the lock (unplug, a fault) have it

    def _unplugged(self) -> None:
        """Runs every 5 ms while the pty is closed (a subclass with physics keeps it going here)."""

    def _advance(self, now: float) -> None:
        """Runs once per loop pass before a frame may be sent; ``now`` is ``time.monotonic()``."""

    def _frame_angles(self) -> np.ndarray:
        """(H,) rad: the true hinge angles the next frame scans."""
        return self.motion.angles(self.motion_time_s())

    def _scan(self, angles: np.ndarray) -> np.ndarray:
        """The channel values of one frame at ``angles`` (a subclass may inject sensor faults here)."""
        return self.model.scan(angles)

    def _step(self) -> None:
        """One pass of the loop with the pty open: wait for input or the next frame, at most 5 ms."""
        master = self._master
        assert master is not None
        now = time.monotonic()
        wait = 0.005
        if self._rate_hz:
            wait = min(wait, max(0.0, self._next_frame_s - now))
        try:
            ready, _, _ = select.select([master], [], [], wait)
            if ready:
                data = os.read(master, 4096)
                for line in self._rx.feed(data):
                    self._handle_line(line)
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            pass  # the slave side went away; keep serving until unplugged or closed
        now = time.monotonic()
        self._check_watchdog(now)
        self._advance(now)
        if self._rate_hz and now >= self._next_frame_s:
            self._emit_frame()
            period = 1.0 / self._rate_hz
            self._next_frame_s += period
            if self._next_frame_s < now - period:  # far behind (a stall): skip ahead, numbering nothing
                self._next_frame_s = now + period
        self._flush_tx()

    def _flush_tx(self) -> None:
        if not self._tx or self._master is None:
            return
        try:
            n = os.write(self._master, self._tx)
            del self._tx[:n]
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            self._tx.clear()

    def _emit_frame(self) -> None:
        seq = self._seq
        self._seq = (self._seq + 1) % protocol.SEQ_MODULUS
        angles = self._frame_angles()
        values = self._scan(angles)
        if len(self._tx) > _TX_RING_BYTES:
            self.stats.frames_dropped += 1  # the board drops it; the host sees a gap
            return
        frame = protocol.Frame(seq, self.board_time_us(), values)
        self._tx += protocol.encode_frame(frame)
        self.stats.frames_sent += 1
        self.true_angles[seq] = angles
        self._true_order.append(seq)
        if len(self._true_order) > 100_000:
            self.true_angles.pop(self._true_order.popleft(), None)

    def _check_watchdog(self, now: float) -> None:
        if any(self._duty) and now - self._last_valid_s > self._watchdog_ms / 1e3:
            self._duty = [0] * self.n_heaters
            self.stats.watchdog_trips += 1
            event = protocol.watchdog_event(self.board_time_us(), self._watchdog_ms / 1e3)
            self._tx += protocol.encode_event(event)

    def _handle_line(self, line: bytes) -> None:
        if not line.endswith(b"\n"):
            reply = protocol.CommandError("?", "too_long").reply()  # LineSplitter cut an over-long line
        else:
            try:
                command = protocol.parse_command(line)
            except protocol.CommandError as e:
                if e.code not in ("overflow", "too_long", "format", "checksum"):
                    self._last_valid_s = time.monotonic()
                reply = e.reply()
            else:
                if command is None:
                    return
                self._last_valid_s = time.monotonic()
                reply = self._execute(command)
        if reply.ok:
            self.stats.commands += 1
        else:
            self.stats.errors += 1
        self.stats.by_command[reply.command] = self.stats.by_command.get(reply.command, 0) + 1
        self._tx += protocol.encode_reply(reply)

    def _execute(self, command: protocol.Command) -> protocol.Reply:
        name, args = command.name, command.args
        if name == "PING":
            return protocol.ok_reply("PING", self.board_time_us())
        if name == "VER":
            return protocol.VersionInfo(protocol.PROTOCOL_VERSION, FIRMWARE).to_reply()
        if name == "INFO":
            return protocol.BoardInfo(
                self.model.n_channels,
                self.n_heaters,
                self.max_rate_hz,
                self._watchdog_ms / 1e3,
                self.model.settle_us / 1e6,
            ).to_reply()
        if name == "DUTY":
            channel, permille = args
            if channel >= self.n_heaters:
                return protocol.CommandError("DUTY", "channel", f"0-{self.n_heaters - 1}").reply()
            self._duty[channel] = permille
            return protocol.ok_reply("DUTY", channel, permille)
        if name == "OFF":
            self._duty = [0] * self.n_heaters
            return protocol.ok_reply("OFF")
        if name == "STREAM":
            (rate,) = args
            if rate > self.max_rate_hz:
                return protocol.CommandError("STREAM", "range", f"1-{self.max_rate_hz}").reply()
            self._rate_hz = rate
            self._next_frame_s = time.monotonic()  # the first frame follows at once
            return protocol.ok_reply("STREAM", rate)
        if name == "STOP":
            self._rate_hz = 0
            return protocol.ok_reply("STOP")
        if name == "WDT":
            (self._watchdog_ms,) = args
            return protocol.ok_reply("WDT", self._watchdog_ms)
        return protocol.CommandError("?", "unknown").reply()  # pragma: no cover - parse_command checks names
