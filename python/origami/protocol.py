"""Codec of the origami board's serial line protocol, version 1 (specified in ``docs/protocol.md``).

The board scans strain-gauge bend sensors through CD74HC4067 multiplexers and drives SMA heaters with PWM.
Host and board exchange ASCII lines, each sealed with a CRC-16/CCITT-FALSE checksum::

    D,42,1234567,120000,120512,HI,119876*XXXX\\n     data frame: seq, board time (us), values (mOhm)
    OK,INFO,32,12,46,500,50*XXXX\\n                  reply to a command
    ERR,DUTY,channel,0-11*XXXX\\n                    command rejected, with the reason
    EV,WATCHDOG,9876543,500*XXXX\\n                  event the board reports on its own
    DUTY,3,250*XXXX\\n                               command (host to board), duty in per-mille

This module is pure Python and does no I/O. Both ends use it: the host reader (:class:`LineSplitter`,
:func:`parse_line`, :class:`SequenceTracker`, the ``cmd_*`` builders and ``parse_*_reply`` readers) and a
simulated board (:func:`parse_command`, :func:`encode_frame`, :func:`encode_reply`, :func:`encode_event`).

Malformed board-to-host lines raise :class:`ProtocolError`, whose ``kind`` says what was wrong, so a reader
can skip and count them. Rejected commands are :class:`CommandError`, with the board's error code. Bad
arguments to the builders raise ``ValueError`` (or ``TypeError`` for a wrong type) naming the argument.

Examples
--------
>>> from origami.protocol import Frame, encode_frame, parse_line
>>> line = encode_frame(Frame(seq=7, t_us=1000, values=(120000, 120050)))
>>> line
b'D,7,1000,120000,120050*D739\\n'
>>> parse_line(line)
Frame(seq=7, t_us=1000, values=(120000, 120050))
"""

from __future__ import annotations

import binascii
import math
import operator
import re
from dataclasses import dataclass, field
from numbers import Real
from typing import Final, SupportsIndex

import numpy as np

from origami._core import OrigamiError

__all__ = [
    "BAUD",
    "COMMANDS",
    "COMMAND_ERROR_CODES",
    "DUTY_STEPS",
    "ERROR_KINDS",
    "EVENT_BOOT",
    "EVENT_WATCHDOG",
    "MAX_CHANNELS",
    "MAX_COMMAND_LINE",
    "MAX_HEATERS",
    "MAX_LINE",
    "OVER_RANGE",
    "PROTOCOL_VERSION",
    "RATE_MAX_HZ",
    "RATE_MIN_HZ",
    "RESET_CAUSES",
    "SEQ_MODULUS",
    "TIME_MODULUS",
    "UNDER_RANGE",
    "VALUE_MAX",
    "WATCHDOG_DEFAULT_S",
    "WATCHDOG_MAX_S",
    "WATCHDOG_MIN_S",
    "BoardInfo",
    "Command",
    "CommandError",
    "Event",
    "Frame",
    "LineSplitter",
    "ProtocolError",
    "Reply",
    "SequenceTracker",
    "VersionInfo",
    "boot_event",
    "cmd_all_off",
    "cmd_info",
    "cmd_ping",
    "cmd_set_duty",
    "cmd_stop",
    "cmd_stream",
    "cmd_version",
    "cmd_watchdog",
    "crc16",
    "encode_command",
    "encode_event",
    "encode_frame",
    "encode_line",
    "encode_reply",
    "expect_reply",
    "ok_reply",
    "parse_command",
    "parse_duty_reply",
    "parse_info_reply",
    "parse_line",
    "parse_ping_reply",
    "parse_stream_reply",
    "parse_version_reply",
    "parse_watchdog_reply",
    "watchdog_event",
]

PROTOCOL_VERSION: Final = 1
"""Protocol version this module speaks, as reported by ``VER`` and the ``BOOT`` event."""

BAUD: Final = 115200
"""Default line rate, 8 data bits, no parity, 1 stop bit."""

MAX_LINE: Final = 1024
"""Longest board-to-host line in bytes, newline included; longer ones are garbage."""

MAX_COMMAND_LINE: Final = 64
"""Longest host-to-board line in bytes, newline (and a CR before it) included."""

MAX_CHANNELS: Final = 64
"""Most sensor channels a frame may carry (four 16-channel multiplexers)."""

MAX_HEATERS: Final = 64
"""Heater channels are numbered ``0 .. MAX_HEATERS - 1`` by the protocol; a board fits fewer (see INFO)."""

VALUE_MAX: Final = 999_999_999
"""Largest channel value in milliohms (at most nine digits on the wire)."""

UNDER_RANGE: Final = -1
"""Channel value of a reading below the front end's range (wire token ``LO``: short or clipped low)."""

OVER_RANGE: Final = -2
"""Channel value of a reading above the front end's range (wire token ``HI``: open gauge or clipped high)."""

SEQ_MODULUS: Final = 1 << 16
"""Frame sequence numbers count modulo this."""

TIME_MODULUS: Final = 1 << 32
"""Board timestamps are microseconds modulo this (about 71.6 minutes)."""

DUTY_STEPS: Final = 1000
"""Heater duty travels as per-mille, an integer ``0 .. DUTY_STEPS``."""

RATE_MIN_HZ: Final = 1
RATE_MAX_HZ: Final = 1000
WATCHDOG_MIN_S: Final = 0.02
WATCHDOG_MAX_S: Final = 60.0
WATCHDOG_DEFAULT_S: Final = 0.5

EVENT_BOOT: Final = "BOOT"
EVENT_WATCHDOG: Final = "WATCHDOG"

RESET_CAUSES: Final = ("power", "external", "brownout", "watchdog", "jtag", "unknown")
"""Reset causes a ``BOOT`` event may name."""

ERROR_KINDS: Final = ("partial", "garbage", "checksum", "field_count", "value")
"""Values of :attr:`ProtocolError.kind`, in the order :func:`parse_line` checks for them."""

COMMANDS: Final[dict[str, int]] = {
    "PING": 0,
    "VER": 0,
    "INFO": 0,
    "DUTY": 2,
    "OFF": 0,
    "STREAM": 1,
    "STOP": 0,
    "WDT": 1,
}
"""Command names and how many integer arguments each takes."""

COMMAND_ERROR_CODES: Final[dict[str, str]] = {
    "overflow": "bytes of the command line were lost (receive overflow or UART framing error)",
    "too_long": f"command line longer than {MAX_COMMAND_LINE} bytes",
    "format": "non-printable byte, or the line does not end in a single '*XXXX' checksum",
    "checksum": "checksum does not match the line",
    "unknown": "unknown command",
    "arity": "wrong number of arguments",
    "number": "argument is not a canonical decimal integer",
    "range": "argument outside its range",
    "channel": "no such heater channel on this board",
}
"""Error codes of ``ERR`` replies and what each means, in the order the board checks for them."""

_U32_MAX = (1 << 32) - 1
_WATCHDOG_MIN_MS = 20
_WATCHDOG_MAX_MS = 60_000

# Each reply and event with a fixed layout: the type of each field, "u32" (canonical decimal) or "text". A
# line may carry more fields than listed: later protocol versions append, they never reorder.
_REPLY_FIELDS: Final[dict[str, tuple[str, ...]]] = {
    "PING": ("u32",),
    "VER": ("u32", "text"),
    "INFO": ("u32", "u32", "u32", "u32", "u32"),
    "DUTY": ("u32", "u32"),
    "OFF": (),
    "STREAM": ("u32",),
    "STOP": (),
    "WDT": ("u32",),
}
_EVENT_FIELDS: Final[dict[str, tuple[str, ...]]] = {
    EVENT_BOOT: ("u32", "text"),
    EVENT_WATCHDOG: ("u32",),
}

_TAGS = frozenset({"D", "OK", "ERR", "EV"})
_PRINTABLE = re.compile(rb"[\x20-\x7e]*")
_HEX4 = re.compile(r"[0-9A-F]{4}")
_HEX4_BYTES = re.compile(rb"[0-9A-F]{4}")
_DECIMAL = re.compile(r"0|[1-9][0-9]{0,9}")
_DECIMAL_BYTES = re.compile(rb"0|[1-9][0-9]{0,9}")
_NAME = re.compile(r"[A-Z][A-Z0-9_]{0,15}")
_CODE = re.compile(r"[a-z][a-z0-9_]{0,15}")
_TEXT = re.compile(r"[\x20-\x29\x2b\x2d-\x7e]*")  # printable ASCII without ',' and '*'


class ProtocolError(OrigamiError):
    """A board-to-host line that is not a valid protocol line.

    Parameters
    ----------
    kind : str
        What was wrong, one of :data:`ERROR_KINDS`:

        - ``"partial"``: the line has no terminating newline (a read timed out mid-line);
        - ``"garbage"``: too long, a non-printable byte, or not starting with a known tag (``D``, ``OK``,
          ``ERR``, ``EV``): typically the tail of a line the reader joined halfway;
        - ``"checksum"``: the ``*XXXX`` checksum is missing, malformed or does not match;
        - ``"field_count"``: too few or too many fields for the line's type;
        - ``"value"``: a field is not a canonical number, or is out of its range.
    message : str
        Human-readable detail.
    """

    def __init__(self, kind: str, message: str) -> None:
        if kind not in ERROR_KINDS:
            raise ValueError(f"kind must be one of {ERROR_KINDS}, not {kind!r}")
        super().__init__(f"{kind}: {message}")
        self.kind = kind
        self.message = message


class CommandError(OrigamiError):
    """A command the board rejects (or would reject), with the code of its ``ERR`` reply.

    Raised by :func:`parse_command` on the board's side and by :meth:`Reply.raise_for_error` on the host's.

    Parameters
    ----------
    command : str
        The command's name, or ``"?"`` when the line failed before its name could be trusted.
    code : str
        One of :data:`COMMAND_ERROR_CODES` (a later firmware may send others).
    detail : str, optional
        Extra text the reply carries; for ``range`` and ``channel`` errors the allowed range, ``"lo-hi"``.
    """

    def __init__(self, command: str, code: str, detail: str | None = None) -> None:
        meaning = COMMAND_ERROR_CODES.get(code, "error")
        suffix = f" (allowed {detail})" if detail else ""
        super().__init__(f"{command} rejected, {code}: {meaning}{suffix}")
        self.command = command
        self.code = code
        self.detail = detail

    def reply(self) -> Reply:
        """The ``ERR`` reply a board sends for this error."""
        return Reply(self.command, (self.detail,) if self.detail else (), error=self.code)


def crc16(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE of ``data``: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR.

    Parameters
    ----------
    data : bytes-like
        The bytes of a line before its ``*``.

    Returns
    -------
    int
        The checksum, 0..0xFFFF. ``crc16(b"123456789") == 0x29B1``.
    """
    # binascii.crc_hqx is exactly this CRC (MSB-first 0x1021) with a caller-chosen initial value, in C.
    return binascii.crc_hqx(data, 0xFFFF)


def encode_line(body: str | bytes) -> bytes:
    """Seals a line: ``body + "*" + 4 upper-case hex digits of crc16(body) + "\\n"``.

    Parameters
    ----------
    body : str or bytes
        Printable ASCII without ``*`` or newline.

    Returns
    -------
    bytes
        The line as sent on the wire.
    """
    raw = body.encode("ascii") if isinstance(body, str) else bytes(body)
    if not _PRINTABLE.fullmatch(raw) or b"*" in raw:
        raise ValueError(f"body must be printable ASCII without '*', got {raw!r}")
    return b"%s*%04X\n" % (raw, crc16(raw))


def _check_u32(name: str, value: object, lo: int = 0, hi: int = _U32_MAX) -> int:
    if isinstance(value, bool) or not hasattr(value, "__index__"):
        raise TypeError(f"{name} must be an integer, not {type(value).__name__}")
    number = operator.index(value)  # type: ignore[call-overload]
    if not lo <= number <= hi:
        raise ValueError(f"{name} must be in {lo}..{hi}, got {number}")
    return number


def _check_text(name: str, value: object, pattern: re.Pattern[str], what: str) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, not {type(value).__name__}")
    if not pattern.fullmatch(value):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return value


def _schema_problem(layout: tuple[str, ...] | None, fields: tuple[str, ...]) -> tuple[str, str] | None:
    """(kind, message) of the first way ``fields`` break ``layout``, or None; unknown layouts pass."""
    if layout is None:
        return None
    if len(fields) < len(layout):
        return "field_count", f"{len(fields)} fields, {len(layout)} expected"
    for index, (kind, text) in enumerate(zip(layout, fields[: len(layout)], strict=True)):
        if kind == "u32" and not _is_u32(text):
            return "value", f"field {index} {text!r} is not a decimal integer 0..{_U32_MAX}"
    return None


def _is_u32(text: str) -> bool:
    return _DECIMAL.fullmatch(text) is not None and int(text) <= _U32_MAX


@dataclass(frozen=True)
class Frame:
    """One scan of every sensor channel.

    Parameters
    ----------
    seq : int
        Frame sequence number, 0..65535, wrapping; a frame the board could not send still used its number.
    t_us : int
        Board time at the start of the scan, microseconds modulo 2**32.
    values : tuple of int
        ``(n_channels,)`` resistances in milliohms, 0..:data:`VALUE_MAX`, in channel order; a reading outside
        the front end's range is :data:`UNDER_RANGE` or :data:`OVER_RANGE`. Any iterable of integers (a numpy
        integer array too) is accepted and stored as a tuple of ``int``.
    received_s : float, optional
        Host ``time.monotonic()`` when the reader parsed the frame off the wire (not part of the line, and
        not compared), so latency can be measured from arrival rather than from when it was dequeued.
    """

    seq: int
    t_us: int
    values: tuple[int, ...]
    received_s: float | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "seq", _check_u32("seq", self.seq, 0, SEQ_MODULUS - 1))
        object.__setattr__(self, "t_us", _check_u32("t_us", self.t_us, 0, TIME_MODULUS - 1))
        if isinstance(self.values, np.ndarray) and self.values.dtype.kind not in "iu":
            raise TypeError(f"values must hold integers, not {self.values.dtype}")
        values = tuple(self.values)
        if not 1 <= len(values) <= MAX_CHANNELS:
            raise ValueError(f"values must have 1..{MAX_CHANNELS} channels, got {len(values)}")
        checked = []
        for index, value in enumerate(values):
            # OVER_RANGE (-2) and UNDER_RANGE (-1) are the only negative values the range admits.
            checked.append(_check_u32(f"values[{index}]", value, OVER_RANGE, VALUE_MAX))
        object.__setattr__(self, "values", tuple(checked))

    @property
    def n_channels(self) -> int:
        """Number of channels in the frame."""
        return len(self.values)

    def saturated(self) -> np.ndarray:
        """``(n_channels,)`` bool: which channels read :data:`UNDER_RANGE` or :data:`OVER_RANGE`."""
        return np.array(self.values, dtype=np.int64) < 0

    def resistances_ohm(self) -> np.ndarray:
        """``(n_channels,)`` float64, ohm: the resistances, NaN where a channel is out of range."""
        raw = np.array(self.values, dtype=np.float64)
        raw[raw < 0] = np.nan
        return raw / 1000.0


@dataclass(frozen=True)
class Event:
    """A line the board sends on its own: ``EV,<name>,<t_us>[,<field>...]``.

    Parameters
    ----------
    name : str
        :data:`EVENT_BOOT` (fields: protocol version, reset cause) or :data:`EVENT_WATCHDOG` (field: the
        timeout in ms); hosts ignore names they do not know.
    t_us : int
        Board time of the event, microseconds modulo 2**32.
    fields : tuple of str
        The remaining fields, as text.
    """

    name: str
    t_us: int
    fields: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        _check_text("name", self.name, _NAME, "an upper-case name")
        object.__setattr__(self, "t_us", _check_u32("t_us", self.t_us, 0, TIME_MODULUS - 1))
        fields = tuple(self.fields)
        for index, text in enumerate(fields):
            _check_text(f"fields[{index}]", text, _TEXT, "printable ASCII without ',' or '*'")
        problem = _schema_problem(_EVENT_FIELDS.get(self.name), fields)
        if problem is not None:
            raise ValueError(f"{self.name} event: {problem[1]}")
        object.__setattr__(self, "fields", fields)


@dataclass(frozen=True)
class Reply:
    """The board's answer to a command: ``OK,<command>[,<field>...]`` or ``ERR,<command>,<code>[,<detail>]``.

    Parameters
    ----------
    command : str
        The command answered, ``"?"`` for an error about a line whose name could not be trusted.
    fields : tuple of str
        The reply's fields as text; for an error, the optional detail.
    error : str or None
        The error code of an ``ERR`` reply (see :data:`COMMAND_ERROR_CODES`), None for ``OK``.
    """

    command: str
    fields: tuple[str, ...] = ()
    error: str | None = None

    def __post_init__(self) -> None:
        if not (self.error is not None and self.command == "?"):
            _check_text("command", self.command, _NAME, "an upper-case command name")
        fields = tuple(self.fields)
        for index, text in enumerate(fields):
            _check_text(f"fields[{index}]", text, _TEXT, "printable ASCII without ',' or '*'")
        if self.error is None:
            problem = _schema_problem(_REPLY_FIELDS.get(self.command), fields)
            if problem is not None:
                raise ValueError(f"OK {self.command} reply: {problem[1]}")
        else:
            _check_text("error", self.error, _CODE, "a lower-case error code")
        object.__setattr__(self, "fields", fields)

    @property
    def ok(self) -> bool:
        """True for an ``OK`` reply."""
        return self.error is None

    def raise_for_error(self) -> None:
        """Raises :class:`CommandError` if this is an ``ERR`` reply."""
        if self.error is not None:
            raise CommandError(self.command, self.error, ",".join(self.fields) or None)


def ok_reply(command: str, *fields: int | str) -> Reply:
    """An ``OK`` reply, integers written in decimal: ``ok_reply("PING", 123)`` is ``OK,PING,123``."""
    texts = []
    for index, value in enumerate(fields):
        texts.append(value if isinstance(value, str) else str(_check_u32(f"fields[{index}]", value)))
    return Reply(command, tuple(texts))


@dataclass(frozen=True)
class Command:
    """A host-to-board command, as :func:`parse_command` returns it and :func:`encode_command` writes it.

    Parameters
    ----------
    name : str
        One of :data:`COMMANDS`.
    args : tuple of int
        Its integer arguments: ``DUTY`` channel and per-mille duty (0..1000), ``STREAM`` rate in Hz
        (1..1000), ``WDT`` timeout in ms (20..60000).
    """

    name: str
    args: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if self.name not in COMMANDS:
            raise ValueError(f"name must be one of {sorted(COMMANDS)}, got {self.name!r}")
        args = tuple(_check_u32(f"args[{i}]", a) for i, a in enumerate(self.args))
        if len(args) != COMMANDS[self.name]:
            raise ValueError(f"{self.name} takes {COMMANDS[self.name]} arguments, got {len(args)}")
        limits = _ARG_LIMITS.get(self.name)
        if limits is not None:
            index, lo, hi = limits
            if not lo <= args[index] <= hi:
                raise ValueError(f"{self.name} argument {index} must be in {lo}..{hi}, got {args[index]}")
        object.__setattr__(self, "args", args)


# Protocol-level range of one argument per command: (argument index, lo, hi). A board narrows STREAM further.
_ARG_LIMITS: Final[dict[str, tuple[int, int, int]]] = {
    "DUTY": (1, 0, DUTY_STEPS),
    "STREAM": (0, RATE_MIN_HZ, RATE_MAX_HZ),
    "WDT": (0, _WATCHDOG_MIN_MS, _WATCHDOG_MAX_MS),
}


@dataclass(frozen=True)
class BoardInfo:
    """The board's shape and limits, from the ``INFO`` reply.

    Parameters
    ----------
    n_channels : int
        Sensor channels per frame (16 per multiplexer).
    n_heaters : int
        Heater channels, numbered from 0.
    max_rate_hz : int
        Highest stream rate the board accepts.
    watchdog_s : float
        Current heater watchdog timeout, s (sent in whole milliseconds).
    settle_s : float
        Multiplexer settling time before each conversion, s (sent in whole microseconds).
    """

    n_channels: int
    n_heaters: int
    max_rate_hz: int
    watchdog_s: float
    settle_s: float

    def to_reply(self) -> Reply:
        """The ``OK,INFO`` reply a board sends."""
        return ok_reply(
            "INFO",
            self.n_channels,
            self.n_heaters,
            self.max_rate_hz,
            round(self.watchdog_s * 1e3),
            round(self.settle_s * 1e6),
        )


@dataclass(frozen=True)
class VersionInfo:
    """The ``VER`` reply: protocol version and firmware identification (``name/version``)."""

    protocol: int
    firmware: str

    def to_reply(self) -> Reply:
        """The ``OK,VER`` reply a board sends."""
        return ok_reply("VER", self.protocol, self.firmware)


def boot_event(t_us: int, cause: str = "power") -> Event:
    """The ``BOOT`` event a board sends once at start-up; ``cause`` is one of :data:`RESET_CAUSES`."""
    if cause not in RESET_CAUSES:
        raise ValueError(f"cause must be one of {RESET_CAUSES}, got {cause!r}")
    return Event(EVENT_BOOT, t_us, (str(PROTOCOL_VERSION), cause))


def watchdog_event(t_us: int, timeout_s: float) -> Event:
    """The ``WATCHDOG`` event: every heater was turned off after ``timeout_s`` without a command."""
    return Event(EVENT_WATCHDOG, t_us, (str(_watchdog_ms(timeout_s)),))


def _value_token(value: int) -> str:
    if value == UNDER_RANGE:
        return "LO"
    if value == OVER_RANGE:
        return "HI"
    return str(value)


def encode_frame(frame: Frame) -> bytes:
    """The wire line of a frame: ``D,<seq>,<t_us>,<v0>,...,<vN-1>*XXXX\\n``."""
    body = f"D,{frame.seq},{frame.t_us}," + ",".join(map(_value_token, frame.values))
    return encode_line(body)


def encode_event(event: Event) -> bytes:
    """The wire line of an event: ``EV,<name>,<t_us>[,<field>...]*XXXX\\n``."""
    return encode_line(",".join(("EV", event.name, str(event.t_us), *event.fields)))


def encode_reply(reply: Reply) -> bytes:
    """The wire line of a reply: ``OK,<command>,...`` or ``ERR,<command>,<code>[,<detail>]``."""
    if reply.error is None:
        return encode_line(",".join(("OK", reply.command, *reply.fields)))
    return encode_line(",".join(("ERR", reply.command, reply.error, *reply.fields)))


def encode_command(command: Command) -> bytes:
    """The wire line of a command: ``<NAME>[,<arg>...]*XXXX\\n``."""
    return encode_line(",".join((command.name, *map(str, command.args))))


def _as_bytes(line: object) -> bytes:
    if not isinstance(line, bytes | bytearray | memoryview):
        raise TypeError(f"line must be bytes, not {type(line).__name__}")
    return bytes(line)


def _field_u32(text: str, what: str, hi: int) -> int:
    if _DECIMAL.fullmatch(text) is None:
        raise ProtocolError("value", f"{what} {text!r} is not a canonical decimal integer")
    number = int(text)
    if number > hi:
        raise ProtocolError("value", f"{what} {number} is above {hi}")
    return number


def _parse_frame(fields: list[str], n_channels: int | None) -> Frame:
    n_values = len(fields) - 2
    if n_values < 1 or n_values > MAX_CHANNELS:
        raise ProtocolError("field_count", f"frame with {n_values} values, 1..{MAX_CHANNELS} allowed")
    if n_channels is not None and n_values != n_channels:
        raise ProtocolError("field_count", f"frame with {n_values} values, {n_channels} expected")
    seq = _field_u32(fields[0], "seq", SEQ_MODULUS - 1)
    t_us = _field_u32(fields[1], "t_us", TIME_MODULUS - 1)
    values = []
    for index, text in enumerate(fields[2:]):
        if text == "LO":
            values.append(UNDER_RANGE)
        elif text == "HI":
            values.append(OVER_RANGE)
        else:
            values.append(_field_u32(text, f"channel {index} value", VALUE_MAX))
    return Frame(seq, t_us, tuple(values))


def _parse_event(fields: list[str]) -> Event:
    if len(fields) < 2:
        raise ProtocolError("field_count", f"event with {len(fields)} fields, at least 2 expected")
    name, t_text, *rest = fields
    if _NAME.fullmatch(name) is None:
        raise ProtocolError("value", f"event name {name!r} is not an upper-case name")
    t_us = _field_u32(t_text, "t_us", TIME_MODULUS - 1)
    problem = _schema_problem(_EVENT_FIELDS.get(name), tuple(rest))
    if problem is not None:
        raise ProtocolError(problem[0], f"{name} event: {problem[1]}")
    return Event(name, t_us, tuple(rest))


def _parse_reply(tag: str, fields: list[str]) -> Reply:
    if tag == "OK":
        if not fields:
            raise ProtocolError("field_count", "OK reply without a command name")
        command, *rest = fields
        if _NAME.fullmatch(command) is None:
            raise ProtocolError("value", f"command {command!r} is not an upper-case name")
        problem = _schema_problem(_REPLY_FIELDS.get(command), tuple(rest))
        if problem is not None:
            raise ProtocolError(problem[0], f"OK {command} reply: {problem[1]}")
        return Reply(command, tuple(rest))
    if len(fields) < 2:
        raise ProtocolError("field_count", f"ERR reply with {len(fields)} fields, at least 2 expected")
    command, code, *rest = fields
    if command != "?" and _NAME.fullmatch(command) is None:
        raise ProtocolError("value", f"command {command!r} is not an upper-case name or '?'")
    if _CODE.fullmatch(code) is None:
        raise ProtocolError("value", f"error code {code!r} is not a lower-case code")
    return Reply(command, tuple(rest), error=code)


def parse_line(
    line: bytes | bytearray | memoryview, *, n_channels: int | None = None
) -> Frame | Event | Reply:
    """Decodes one board-to-host line.

    Parameters
    ----------
    line : bytes-like
        One line, its ``\\n`` included (a ``\\r`` before it is ignored), as :class:`LineSplitter` yields them.
    n_channels : int, optional
        The board's channel count (from ``INFO``): a frame with another number of values is rejected.

    Returns
    -------
    Frame, Event or Reply
        The decoded line. Replies and events of unknown names are returned as they are, so a host keeps
        working with a newer board; their known fields are checked.

    Raises
    ------
    ProtocolError
        For any line that is not valid, with ``kind`` one of :data:`ERROR_KINDS`; never any other exception
        for bytes input.
    """
    raw = _as_bytes(line)
    if len(raw) > MAX_LINE:
        raise ProtocolError("garbage", f"line of {len(raw)} bytes, longer than {MAX_LINE}")
    if not raw.endswith(b"\n"):
        raise ProtocolError("partial", f"no newline after {len(raw)} bytes")
    content = raw[:-2] if raw.endswith(b"\r\n") else raw[:-1]
    if _PRINTABLE.fullmatch(content) is None:
        offset = next(i for i, b in enumerate(content) if not 0x20 <= b <= 0x7E)
        raise ProtocolError("garbage", f"byte 0x{content[offset]:02x} at offset {offset} is not ASCII text")
    text = content.decode("ascii")
    tag = re.split(r"[,*]", text, maxsplit=1)[0]
    if tag not in _TAGS:
        raise ProtocolError("garbage", f"line starts with {tag[:16]!r}, not a known tag")
    star = text.rfind("*")
    if star < 0 or _HEX4.fullmatch(text, star + 1) is None:
        raise ProtocolError("checksum", "line does not end in '*' and four upper-case hex digits")
    body = text[:star]
    expected = crc16(content[:star])
    sent = int(text[star + 1 :], 16)
    if sent != expected:
        raise ProtocolError("checksum", f"checksum {sent:04X} sent, {expected:04X} computed")
    if "*" in body:
        raise ProtocolError("garbage", "more than one '*' in the line")
    fields = body.split(",")[1:]
    if tag == "D":
        return _parse_frame(fields, n_channels)
    if tag == "EV":
        return _parse_event(fields)
    return _parse_reply(tag, fields)


def parse_command(line: bytes | bytearray | memoryview) -> Command | None:
    """Decodes one host-to-board command line exactly as the firmware does.

    Parameters
    ----------
    line : bytes-like
        One line, its ``\\n`` included (a ``\\r`` before it is ignored).

    Returns
    -------
    Command or None
        The command; None for an empty line, which a board ignores without a reply.

    Raises
    ------
    CommandError
        When the board would reply ``ERR``; ``error.reply()`` is that reply. The checks run in the order of
        :data:`COMMAND_ERROR_CODES`; a board adds ``channel`` (heater not fitted) and narrows the ``STREAM``
        rate to its maximum, which this function cannot know.
    ValueError
        If ``line`` does not end in exactly one newline.
    """
    raw = _as_bytes(line)
    if not raw.endswith(b"\n") or b"\n" in raw[:-1]:
        raise ValueError("line must be exactly one line ending in a newline")
    content = raw[:-1]
    if len(content) > MAX_COMMAND_LINE - 1:
        raise CommandError("?", "too_long")
    if content.endswith(b"\r"):
        content = content[:-1]
    if not content:
        return None
    if _PRINTABLE.fullmatch(content) is None:
        raise CommandError("?", "format")
    if (
        len(content) < 5
        or content[-5] != ord("*")
        or b"*" in content[:-5]
        or _HEX4_BYTES.fullmatch(content, len(content) - 4) is None
    ):
        raise CommandError("?", "format")
    body = content[:-5]
    if crc16(body) != int(content[-4:], 16):
        raise CommandError("?", "checksum")
    name_bytes, *arg_bytes = body.split(b",")
    name = name_bytes.decode("ascii")
    if name not in COMMANDS:
        raise CommandError("?", "unknown")
    if len(arg_bytes) != COMMANDS[name]:
        raise CommandError(name, "arity")
    args = []
    for text in arg_bytes:
        if _DECIMAL_BYTES.fullmatch(text) is None or int(text) > _U32_MAX:
            raise CommandError(name, "number")
        args.append(int(text))
    limits = _ARG_LIMITS.get(name)
    if limits is not None:
        index, lo, hi = limits
        if not lo <= args[index] <= hi:
            raise CommandError(name, "range", f"{lo}-{hi}")
    return Command(name, tuple(args))


def _real(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise TypeError(f"{name} must be a real number, not {type(value).__name__}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, got {number}")
    return number


def _watchdog_ms(timeout_s: float) -> int:
    seconds = _real("timeout_s", timeout_s)
    ms = round(seconds * 1e3)
    if not _WATCHDOG_MIN_MS <= ms <= _WATCHDOG_MAX_MS:
        raise ValueError(f"timeout_s must be in {WATCHDOG_MIN_S}..{WATCHDOG_MAX_S} s, got {seconds}")
    return ms


def cmd_set_duty(channel: SupportsIndex, duty_frac: float) -> bytes:
    """``DUTY,<channel>,<per-mille>``: sets one heater's PWM duty.

    Parameters
    ----------
    channel : int
        Heater channel (any integer type), 0..63 by the protocol; the board rejects a channel it does not
        fit with a ``channel`` error.
    duty_frac : float
        Duty as a fraction 0..1, sent rounded to the nearest per-mille; 0 holds the pin low.

    Returns
    -------
    bytes
        The command line. The board answers ``OK,DUTY,<channel>,<per-mille>``.
    """
    ch = _check_u32("channel", channel, 0, MAX_HEATERS - 1)
    duty = _real("duty_frac", duty_frac)
    if not 0.0 <= duty <= 1.0:
        raise ValueError(f"duty_frac must be in 0..1, got {duty}")
    return encode_command(Command("DUTY", (ch, round(duty * DUTY_STEPS))))


def cmd_all_off() -> bytes:
    """``OFF``: every heater off. The board answers ``OK,OFF``."""
    return encode_command(Command("OFF"))


def cmd_version() -> bytes:
    """``VER``: protocol and firmware version. The board answers ``OK,VER,<protocol>,<firmware>``."""
    return encode_command(Command("VER"))


def cmd_info() -> bytes:
    """``INFO``: channel and heater counts and limits; see :func:`parse_info_reply`."""
    return encode_command(Command("INFO"))


def cmd_stream(rate_hz: float) -> bytes:
    """``STREAM,<rate>``: start (or re-time) streaming frames.

    Parameters
    ----------
    rate_hz : int
        Frames per second, a whole number 1..1000; the board refuses rates above its ``max_rate_hz``.
    """
    rate = _real("rate_hz", rate_hz)
    if not rate.is_integer():
        raise ValueError(f"rate_hz must be a whole number of Hz, got {rate}")
    if not RATE_MIN_HZ <= rate <= RATE_MAX_HZ:
        raise ValueError(f"rate_hz must be in {RATE_MIN_HZ}..{RATE_MAX_HZ}, got {rate:g}")
    return encode_command(Command("STREAM", (int(rate),)))


def cmd_stop() -> bytes:
    """``STOP``: stop streaming. The board answers ``OK,STOP``."""
    return encode_command(Command("STOP"))


def cmd_ping() -> bytes:
    """``PING``: keepalive for the heater watchdog; the board answers ``OK,PING,<t_us>``."""
    return encode_command(Command("PING"))


def cmd_watchdog(timeout_s: float) -> bytes:
    """``WDT,<ms>``: sets the heater watchdog timeout.

    Parameters
    ----------
    timeout_s : float
        0.02..60 s, sent rounded to whole milliseconds. The board turns every heater off when no valid command
        arrives for this long.
    """
    return encode_command(Command("WDT", (_watchdog_ms(timeout_s),)))


def expect_reply(reply: Frame | Event | Reply, command: str) -> Reply:
    """Checks that ``reply`` is the ``OK`` answer to ``command`` and returns it.

    Raises
    ------
    CommandError
        If it is the board's ``ERR`` reply to ``command`` (or to a line it could not read, ``"?"``).
    ValueError
        If it is anything else: a frame, an event, or the reply to another command.
    """
    if not isinstance(reply, Reply):
        raise ValueError(f"expected the reply to {command}, got {type(reply).__name__}")
    if reply.error is not None and reply.command in (command, "?"):
        reply.raise_for_error()
    if reply.command != command or reply.error is not None:
        raise ValueError(f"expected the reply to {command}, got one to {reply.command}")
    return reply


def parse_ping_reply(reply: Reply) -> int:
    """Board time in microseconds from ``OK,PING,<t_us>``."""
    return int(expect_reply(reply, "PING").fields[0])


def parse_version_reply(reply: Reply) -> VersionInfo:
    """Protocol version and firmware identification from ``OK,VER,<protocol>,<firmware>``."""
    fields = expect_reply(reply, "VER").fields
    return VersionInfo(int(fields[0]), fields[1])


def parse_info_reply(reply: Reply) -> BoardInfo:
    """Board shape and limits from ``OK,INFO,<channels>,<heaters>,<max rate>,<watchdog ms>,<settle us>``."""
    fields = [int(text) for text in expect_reply(reply, "INFO").fields[:5]]
    return BoardInfo(fields[0], fields[1], fields[2], fields[3] / 1e3, fields[4] / 1e6)


def parse_duty_reply(reply: Reply) -> tuple[int, float]:
    """``(channel, duty_frac)`` the board set, from ``OK,DUTY,<channel>,<per-mille>``."""
    fields = expect_reply(reply, "DUTY").fields
    return int(fields[0]), int(fields[1]) / DUTY_STEPS


def parse_stream_reply(reply: Reply) -> int:
    """Stream rate in Hz from ``OK,STREAM,<rate>``."""
    return int(expect_reply(reply, "STREAM").fields[0])


def parse_watchdog_reply(reply: Reply) -> float:
    """Watchdog timeout in seconds from ``OK,WDT,<ms>``."""
    return int(expect_reply(reply, "WDT").fields[0]) / 1e3


class LineSplitter:
    """Cuts a byte stream into lines, resynchronising at newlines.

    Every yielded line ends in ``\\n`` except a line longer than :data:`MAX_LINE`: its first
    ``MAX_LINE + 1`` bytes are yielded (so :func:`parse_line` calls it garbage) and the rest is discarded up
    to the next newline.

    Examples
    --------
    >>> splitter = LineSplitter()
    >>> splitter.feed(b"OK,STOP*A708\\nD,1")
    [b'OK,STOP*A708\\n']
    >>> splitter.pending
    3
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._discarding = False

    @property
    def pending(self) -> int:
        """Bytes held back while waiting for a newline."""
        return len(self._buffer)

    def feed(self, data: bytes | bytearray | memoryview) -> list[bytes]:
        """Adds received bytes and returns the lines they complete, oldest first."""
        self._buffer += data
        lines: list[bytes] = []
        while True:
            end = self._buffer.find(b"\n")
            if self._discarding:
                if end < 0:
                    self._buffer.clear()
                    return lines
                del self._buffer[: end + 1]
                self._discarding = False
                continue
            if end < 0:
                if len(self._buffer) > MAX_LINE:
                    lines.append(bytes(self._buffer[: MAX_LINE + 1]))
                    self._buffer.clear()
                    self._discarding = True
                return lines
            if end + 1 > MAX_LINE:
                lines.append(bytes(self._buffer[: MAX_LINE + 1]))
            else:
                lines.append(bytes(self._buffer[: end + 1]))
            del self._buffer[: end + 1]

    def flush(self) -> bytes:
        """Returns and forgets the bytes awaiting a newline (a ``"partial"`` line for :func:`parse_line`)."""
        rest = bytes(self._buffer)
        self._buffer.clear()
        self._discarding = False
        return rest


class SequenceTracker:
    """Detects lost frames from their sequence numbers.

    Feed it every decoded item; it counts the frames missing between consecutive frames, modulo 65536. A
    ``BOOT`` event restarts the count, since a board starts again at 0. Gaps of 65536 frames or more cannot
    be seen; at the fastest rate (1000 Hz) that is over a minute without a single frame.

    Attributes
    ----------
    frames : int
        Frames seen.
    gaps : int
        Places where at least one frame was missing.
    missing : int
        Frames missing in total.
    last_seq : int or None
        Sequence number of the last frame, None before the first (or after a reset).
    """

    def __init__(self) -> None:
        self.frames = 0
        self.gaps = 0
        self.missing = 0
        self.last_seq: int | None = None

    def update(self, item: Frame | Event | Reply) -> int:
        """Accounts for one decoded item.

        Returns
        -------
        int
            For a frame, how many frames are missing just before it (0 when none); 0 for anything else.
        """
        if isinstance(item, Event) and item.name == EVENT_BOOT:
            self.reset()
            return 0
        if not isinstance(item, Frame):
            return 0
        self.frames += 1
        lost = 0 if self.last_seq is None else (item.seq - self.last_seq - 1) % SEQ_MODULUS
        self.last_seq = item.seq
        if lost:
            self.gaps += 1
            self.missing += lost
        return lost

    def reset(self) -> None:
        """Forgets the last sequence number (after a reconnect), keeping the counts."""
        self.last_seq = None
