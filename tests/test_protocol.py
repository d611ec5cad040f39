"""The serial line protocol codec (origami.protocol) against docs/protocol.md."""

from __future__ import annotations

import doctest
import math
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import origami
from origami import protocol
from origami.protocol import (
    ERROR_KINDS,
    MAX_CHANNELS,
    MAX_LINE,
    OVER_RANGE,
    UNDER_RANGE,
    VALUE_MAX,
    BoardInfo,
    Command,
    CommandError,
    Event,
    Frame,
    LineSplitter,
    ProtocolError,
    Reply,
    SequenceTracker,
    VersionInfo,
    boot_event,
    cmd_all_off,
    cmd_info,
    cmd_ping,
    cmd_set_duty,
    cmd_stop,
    cmd_stream,
    cmd_version,
    cmd_watchdog,
    crc16,
    encode_command,
    encode_event,
    encode_frame,
    encode_line,
    encode_reply,
    expect_reply,
    ok_reply,
    parse_command,
    parse_duty_reply,
    parse_info_reply,
    parse_line,
    parse_ping_reply,
    parse_stream_reply,
    parse_version_reply,
    parse_watchdog_reply,
    watchdog_event,
)

PROTOCOL_MD = Path(__file__).resolve().parents[1] / "docs" / "protocol.md"

WORKED_EXAMPLE = (
    b"D,42,1234567,120000,120006,119994,120512,119488,120001,HI,120000,121080,118920,120003,119997,LO,"
    b"120000,120000,120010*4D9C\n"
)


def crc16_bitwise(data: bytes) -> int:
    """The CRC exactly as docs/protocol.md spells it out, one bit at a time."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


values_st = st.one_of(
    st.integers(0, VALUE_MAX), st.integers(100_000, 140_000), st.sampled_from([UNDER_RANGE, OVER_RANGE])
)
frames_st = st.builds(
    Frame,
    seq=st.integers(0, 65535),
    t_us=st.integers(0, 2**32 - 1),
    values=st.lists(values_st, min_size=1, max_size=MAX_CHANNELS).map(tuple),
)
text_st = st.text(
    alphabet=st.characters(min_codepoint=0x20, max_codepoint=0x7E, exclude_characters=",*"), max_size=12
)


def valid_lines() -> list[bytes]:
    return [
        WORKED_EXAMPLE,
        encode_frame(Frame(0, 0, (0,))),
        encode_frame(Frame(65535, 2**32 - 1, (VALUE_MAX,) * MAX_CHANNELS)),
        encode_reply(ok_reply("PING", 8123456)),
        encode_reply(BoardInfo(32, 12, 46, 0.5, 50e-6).to_reply()),
        encode_reply(VersionInfo(1, "origami-board/0.1.0").to_reply()),
        encode_reply(CommandError("DUTY", "channel", "0-11").reply()),
        encode_reply(CommandError("?", "checksum").reply()),
        encode_event(boot_event(1052, "power")),
        encode_event(watchdog_event(9876543, 0.5)),
    ]


# --- checksum -----------------------------------------------------------------------------------------------


def test_crc16_check_value() -> None:
    assert crc16(b"123456789") == 0x29B1
    assert crc16(b"") == 0xFFFF


@given(st.binary(max_size=300))
def test_crc16_matches_the_documented_bit_loop(data: bytes) -> None:
    assert crc16(data) == crc16_bitwise(data)


def test_encode_line_appends_checksum_and_newline() -> None:
    assert encode_line("D,42,1234567,120000,120006") == b"D,42,1234567,120000,120006*C1E0\n"
    assert encode_line(b"PING") == b"PING*6427\n"
    with pytest.raises(ValueError, match="body"):
        encode_line("A*B")
    with pytest.raises(ValueError, match="body"):
        encode_line("A\nB")


# --- the document's examples --------------------------------------------------------------------------------


def test_worked_example_is_in_the_document() -> None:
    text = PROTOCOL_MD.read_text(encoding="utf-8")
    assert WORKED_EXAMPLE.decode().strip() in text
    assert "D,42,1234567,120000,120006*C1E0" in text


def test_worked_example_decodes_as_documented() -> None:
    body = WORKED_EXAMPLE[: WORKED_EXAMPLE.index(b"*")]
    assert len(body) == 116 and len(WORKED_EXAMPLE) == 122
    assert crc16(body) == 0x4D9C
    frame = parse_line(WORKED_EXAMPLE)
    assert isinstance(frame, Frame)
    assert (frame.seq, frame.t_us, frame.n_channels) == (42, 1234567, 16)
    assert frame.values[6] == OVER_RANGE and frame.values[12] == UNDER_RANGE
    assert frame.values[0] == 120000
    assert encode_frame(frame) == WORKED_EXAMPLE
    ohm = frame.resistances_ohm()
    assert ohm.dtype == np.float64 and ohm[0] == 120.0
    assert np.isnan(ohm[6]) and np.isnan(ohm[12]) and np.isfinite(np.delete(ohm, [6, 12])).all()
    assert frame.saturated().tolist() == [i in (6, 12) for i in range(16)]


def document_examples() -> list[tuple[str, str]]:
    """The ``command -> reply`` pairs of section 5."""
    text = PROTOCOL_MD.read_text(encoding="utf-8")
    pairs = re.findall(r"^(\S+\*[0-9A-F]{4}) +-> +(\S+\*[0-9A-F]{4})$", text, flags=re.M)
    assert len(pairs) >= 10
    return pairs


@pytest.mark.parametrize(("command", "reply"), document_examples())
def test_document_command_examples(command: str, reply: str) -> None:
    parsed_reply = parse_line(reply.encode() + b"\n")
    assert isinstance(parsed_reply, Reply)
    try:
        parsed = parse_command(command.encode() + b"\n")
    except CommandError as error:
        assert error.reply() == parsed_reply
    else:
        assert parsed is not None
        assert parsed_reply.command == parsed.name
        assert encode_command(parsed) == command.encode() + b"\n"


def test_document_event_examples() -> None:
    text = PROTOCOL_MD.read_text(encoding="utf-8")
    for line in (encode_event(boot_event(1052, "power")), encode_event(watchdog_event(9876543, 0.5))):
        assert line.decode().strip() in text


# --- round trips --------------------------------------------------------------------------------------------


@given(frames_st)
@example(Frame(0, 0, (0,)))
@example(Frame(65535, 2**32 - 1, (VALUE_MAX,) * MAX_CHANNELS))
def test_frame_round_trip(frame: Frame) -> None:
    line = encode_frame(frame)
    assert len(line) <= MAX_LINE
    assert parse_line(line) == frame
    assert parse_line(line, n_channels=frame.n_channels) == frame
    assert parse_line(line[:-1] + b"\r\n") == frame


@given(st.sampled_from(sorted(protocol.COMMANDS)), st.data())
def test_command_round_trip(name: str, data: st.DataObject) -> None:
    args = {
        "DUTY": (data.draw(st.integers(0, 2**32 - 1)), data.draw(st.integers(0, 1000))),
        "STREAM": (data.draw(st.integers(1, 1000)),),
        "WDT": (data.draw(st.integers(20, 60000)),),
    }.get(name, ())
    command = Command(name, args)
    line = encode_command(command)
    assert parse_command(line) == command
    assert parse_command(line[:-1] + b"\r\n") == command


@given(st.sampled_from(["PING", "STOP", "OFF", "FUTURE_CMD"]), st.lists(text_st, max_size=4))
def test_reply_round_trip(command: str, extra: list[str]) -> None:
    fields = (("5",) if command == "PING" else ()) + tuple(extra)
    reply = Reply(command, fields)
    assert parse_line(encode_reply(reply)) == reply
    error = Reply(command, tuple(extra[:1]), error="range")
    assert parse_line(encode_reply(error)) == error


@given(st.integers(0, 2**32 - 1), st.lists(text_st, max_size=3))
def test_event_round_trip(t_us: int, fields: list[str]) -> None:
    event = Event("SOMETHING_NEW", t_us, tuple(fields))
    assert parse_line(encode_event(event)) == event
    boot = boot_event(t_us, "watchdog")
    assert parse_line(encode_event(boot)) == boot


# --- every error kind ---------------------------------------------------------------------------------------


def sealed(body: str) -> bytes:
    return encode_line(body)


ERROR_EXAMPLES = [
    ("partial", b"D,1,2,120000*ABCD"),
    ("partial", b""),
    ("partial", WORKED_EXAMPLE[:40]),
    ("garbage", b"\n"),
    ("garbage", b"hello world\n"),
    ("garbage", WORKED_EXAMPLE[30:]),  # the tail of a line joined halfway
    ("garbage", b"D,1,2,\xff120000*ABCD\n"),
    ("garbage", b"D,1,2,\x00*ABCD\n"),
    ("garbage", b"OK,PING,1\r\r\n"),
    ("garbage", b"X" * (MAX_LINE + 5) + b"\n"),
    ("garbage", b"d,1,2,3*ABCD\n"),
    ("checksum", b"D,1,2,120000\n"),
    ("checksum", b"D,1,2,120000*abcd\n"),
    ("checksum", b"D,1,2,120000*ABC\n"),
    ("checksum", WORKED_EXAMPLE.replace(b"120512", b"120513")),
    ("checksum", WORKED_EXAMPLE.replace(b"*4D9C", b"*4D9D")),
    ("field_count", sealed("D,1,2")),
    ("field_count", sealed("D,1")),
    ("field_count", sealed("D," + ",".join(["1"] * (MAX_CHANNELS + 3)))),
    ("field_count", sealed("OK")),
    ("field_count", sealed("OK,INFO,32,12,46,500")),
    ("field_count", sealed("OK,PING")),
    ("field_count", sealed("ERR,DUTY")),
    ("field_count", sealed("EV,BOOT")),
    ("field_count", sealed("EV,BOOT,100,1")),
    ("value", sealed("D,1,2,12a000")),
    ("value", sealed("D,1,2,")),
    ("value", sealed("D,1,2,0120000")),
    ("value", sealed("D,1,2,+120000")),
    ("value", sealed("D,1,2,1000000000")),
    ("value", sealed("D,65536,2,120000")),
    ("value", sealed("D,1,4294967296,120000")),
    ("value", sealed("D,1,2,lo")),
    ("value", sealed("D,-1,2,5")),
    ("value", sealed("OK,INFO,32,12,46,500,5x")),
    ("value", sealed("OK,ping,1")),
    ("value", sealed("ERR,DUTY,Channel")),
    ("value", sealed("EV,WATCHDOG,12,abc")),
    ("value", sealed("EV,BOOT,99999999999,1,power")),
]


@pytest.mark.parametrize(("kind", "line"), ERROR_EXAMPLES)
def test_error_kinds(kind: str, line: bytes) -> None:
    with pytest.raises(ProtocolError) as caught:
        parse_line(line)
    assert caught.value.kind == kind
    assert str(caught.value).startswith(kind)


def test_every_error_kind_has_an_example() -> None:
    assert {kind for kind, _ in ERROR_EXAMPLES} == set(ERROR_KINDS)


def test_channel_count_mismatch_is_field_count() -> None:
    with pytest.raises(ProtocolError) as caught:
        parse_line(WORKED_EXAMPLE, n_channels=32)
    assert caught.value.kind == "field_count"


def test_protocol_error_belongs_to_the_origami_tree() -> None:
    assert issubclass(ProtocolError, origami.OrigamiError)
    assert issubclass(CommandError, origami.OrigamiError)
    error = ProtocolError("value", "bad")
    assert (error.kind, error.message) == ("value", "bad")
    with pytest.raises(ValueError, match="kind"):
        ProtocolError("gap", "not a parse error")


def test_parse_line_rejects_non_bytes() -> None:
    with pytest.raises(TypeError, match="bytes"):
        parse_line("D,1,2,3*ABCD\n")  # type: ignore[arg-type]


# --- fuzzing ------------------------------------------------------------------------------------------------


MUTATIONS = ["flip", "set", "delete", "insert", "truncate", "duplicate", "splice"]


def mutate(line: bytes, data: st.DataObject) -> bytes:
    buf = bytearray(line)
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(MUTATIONS))
        pos = data.draw(st.integers(0, max(len(buf) - 1, 0)))
        if op == "flip" and buf:
            buf[pos] ^= 1 << data.draw(st.integers(0, 7))
        elif op == "set" and buf:
            buf[pos] = data.draw(st.sampled_from(b",*\n\r0A-9 \x00\xff"))
        elif op == "delete" and buf:
            del buf[pos]
        elif op == "insert":
            buf.insert(pos, data.draw(st.integers(0, 255)))
        elif op == "truncate":
            del buf[pos:]
        elif op == "duplicate":
            buf[pos:pos] = buf[pos : pos + data.draw(st.integers(1, 20))]
        elif op == "splice":
            other = data.draw(st.sampled_from(valid_lines()))
            buf[pos:] = other[data.draw(st.integers(0, len(other) - 1)) :]
    return bytes(buf)


def check_parse_line_total(line: bytes) -> None:
    """parse_line never raises anything but ProtocolError, and whatever it accepts re-encodes to itself."""
    try:
        item = parse_line(line)
    except ProtocolError as error:
        assert error.kind in ERROR_KINDS
        return
    if isinstance(item, Frame):
        encoded = encode_frame(item)
    elif isinstance(item, Event):
        encoded = encode_event(item)
    else:
        encoded = encode_reply(item)
    assert encoded in (line, line[:-2] + b"\n")


@settings(max_examples=300)
@given(st.binary(max_size=200))
def test_fuzz_random_bytes(line: bytes) -> None:
    check_parse_line_total(line)
    check_parse_line_total(line + b"\n")


@settings(max_examples=500)
@given(st.sampled_from(valid_lines()), st.data())
def test_fuzz_mutated_lines(line: bytes, data: st.DataObject) -> None:
    check_parse_line_total(mutate(line, data))


@settings(max_examples=200)
@given(st.binary(max_size=80).map(lambda b: b.replace(b"\n", b"") + b"\n"))
def test_fuzz_commands_random_bytes(line: bytes) -> None:
    try:
        parse_command(line)
    except CommandError as error:
        assert error.code in protocol.COMMAND_ERROR_CODES
        assert parse_line(encode_reply(error.reply())) == error.reply()


@settings(max_examples=300)
@given(st.sampled_from([cmd_ping(), cmd_set_duty(3, 0.25), cmd_stream(30), cmd_watchdog(0.5)]), st.data())
def test_fuzz_commands_mutated(line: bytes, data: st.DataObject) -> None:
    mutated = mutate(line, data).split(b"\n")[0] + b"\n"
    try:
        command = parse_command(mutated)
    except CommandError as error:
        assert error.code in protocol.COMMAND_ERROR_CODES
    else:
        assert command is None or encode_command(command) in (mutated, mutated[:-2] + b"\n")


def test_line_splitter_never_fails_on_streams() -> None:
    rng = np.random.default_rng(1)
    stream = b"".join(valid_lines()) * 3
    noisy = bytearray(stream)
    for pos in rng.integers(0, len(noisy), 40):
        noisy[pos] = int(rng.integers(0, 256))
    splitter = LineSplitter()
    kinds: dict[str, int] = {}
    good = 0
    for start in range(0, len(noisy), 17):
        for line in splitter.feed(bytes(noisy[start : start + 17])):
            try:
                parse_line(line)
                good += 1
            except ProtocolError as error:
                kinds[error.kind] = kinds.get(error.kind, 0) + 1
    assert good > 0 and sum(kinds.values()) > 0
    assert set(kinds) <= set(ERROR_KINDS)


# --- commands -----------------------------------------------------------------------------------------------


def test_command_encodings() -> None:
    assert cmd_ping() == b"PING*6427\n"
    assert cmd_version() == b"VER*A87C\n"
    assert cmd_info() == b"INFO*01C6\n"
    assert cmd_set_duty(3, 0.25) == b"DUTY,3,250*83F2\n"
    assert cmd_all_off() == b"OFF*7268\n"
    assert cmd_stream(30) == b"STREAM,30*276C\n"
    assert cmd_stop() == b"STOP*AF2E\n"
    assert cmd_watchdog(0.5) == b"WDT,500*9777\n"


def test_command_argument_conversion() -> None:
    assert cmd_set_duty(0, 0) == encode_line("DUTY,0,0")
    assert cmd_set_duty(11, 1.0) == encode_line("DUTY,11,1000")
    assert cmd_set_duty(np.int64(2), np.float64(0.3334)) == encode_line("DUTY,2,333")
    assert cmd_stream(30.0) == cmd_stream(30)
    assert cmd_stream(np.int32(1000)) == encode_line("STREAM,1000")  # type: ignore[arg-type]
    assert cmd_watchdog(0.02) == encode_line("WDT,20")
    assert cmd_watchdog(60) == encode_line("WDT,60000")
    assert cmd_watchdog(0.2504) == encode_line("WDT,250")


@pytest.mark.parametrize(
    ("call", "error", "argument"),
    [
        (lambda: cmd_set_duty(-1, 0.5), ValueError, "channel"),
        (lambda: cmd_set_duty(64, 0.5), ValueError, "channel"),
        (lambda: cmd_set_duty(1.0, 0.5), TypeError, "channel"),  # type: ignore[arg-type]
        (lambda: cmd_set_duty(True, 0.5), TypeError, "channel"),
        (lambda: cmd_set_duty(1, 1.001), ValueError, "duty_frac"),
        (lambda: cmd_set_duty(1, -0.1), ValueError, "duty_frac"),
        (lambda: cmd_set_duty(1, math.nan), ValueError, "duty_frac"),
        (lambda: cmd_set_duty(1, "0.5"), TypeError, "duty_frac"),  # type: ignore[arg-type]
        (lambda: cmd_stream(0), ValueError, "rate_hz"),
        (lambda: cmd_stream(1001), ValueError, "rate_hz"),
        (lambda: cmd_stream(2.5), ValueError, "rate_hz"),
        (lambda: cmd_stream(math.inf), ValueError, "rate_hz"),
        (lambda: cmd_stream(None), TypeError, "rate_hz"),  # type: ignore[arg-type]
        (lambda: cmd_watchdog(0.01), ValueError, "timeout_s"),
        (lambda: cmd_watchdog(61), ValueError, "timeout_s"),
        (lambda: cmd_watchdog(-1), ValueError, "timeout_s"),
        (lambda: cmd_watchdog(math.nan), ValueError, "timeout_s"),
    ],
)
def test_command_argument_validation(
    call: Callable[[], object], error: type[Exception], argument: str
) -> None:
    with pytest.raises(error, match=argument):
        call()


def test_command_dataclass_validation() -> None:
    with pytest.raises(ValueError, match="name"):
        Command("FOLD")
    with pytest.raises(ValueError, match="takes 2 arguments"):
        Command("DUTY", (1,))
    with pytest.raises(ValueError, match=r"0\.\.1000"):
        Command("DUTY", (1, 1001))
    with pytest.raises(ValueError, match="args"):
        Command("STREAM", (2**32,))


COMMAND_ERRORS = [
    (b"X" * 64 + b"\n", "?", "too_long", None),
    (b"PING*6427" + b" " * 55 + b"\n", "?", "too_long", None),
    (b"PING*6427" + b" " * 54 + b"\n", "?", "format", None),
    (b"PING\x00*6427\n", "?", "format", None),
    (b"PING\n", "?", "format", None),
    (b"PING*6427*6427\n", "?", "format", None),
    (b"PING*642a\n", "?", "format", None),
    (b"PING*6428\n", "?", "checksum", None),
    (encode_line("FOLD"), "?", "unknown", None),
    (encode_line("ping"), "?", "unknown", None),
    (encode_line(""), "?", "unknown", None),
    (encode_line("PING,1"), "PING", "arity", None),
    (encode_line("DUTY,1"), "DUTY", "arity", None),
    (encode_line("DUTY,1,x,3"), "DUTY", "arity", None),
    (encode_line("DUTY,1,05"), "DUTY", "number", None),
    (encode_line("DUTY,1,"), "DUTY", "number", None),
    (encode_line("STREAM,4294967296"), "STREAM", "number", None),
    (encode_line("DUTY,1,1001"), "DUTY", "range", "0-1000"),
    (encode_line("STREAM,0"), "STREAM", "range", "1-1000"),
    (encode_line("WDT,19"), "WDT", "range", "20-60000"),
    (encode_line("WDT,60001"), "WDT", "range", "20-60000"),
]


@pytest.mark.parametrize(("line", "command", "code", "detail"), COMMAND_ERRORS)
def test_parse_command_errors(line: bytes, command: str, code: str, detail: str | None) -> None:
    with pytest.raises(CommandError) as caught:
        parse_command(line)
    assert (caught.value.command, caught.value.code, caught.value.detail) == (command, code, detail)
    reply = caught.value.reply()
    assert not reply.ok and reply.error == code
    assert parse_line(encode_reply(reply)) == reply


def test_parse_command_edge_cases() -> None:
    assert parse_command(b"\n") is None
    assert parse_command(b"\r\n") is None
    longest = encode_line("DUTY,63,1000")
    assert len(longest) == 18
    # 63 bytes before the newline is the limit; the CR counts.
    padded = b"PING," + b"1" * 53
    assert len(encode_line(padded)) == 64
    with pytest.raises(CommandError, match="arity"):
        parse_command(encode_line(padded))
    with pytest.raises(CommandError, match="too_long"):
        parse_command(encode_line(padded)[:-1] + b"\r\n")
    with pytest.raises(ValueError, match="newline"):
        parse_command(b"PING*6427")
    with pytest.raises(ValueError, match="newline"):
        parse_command(b"PING*6427\nPING*6427\n")


# --- replies and events -------------------------------------------------------------------------------------


def test_reply_readers() -> None:
    assert parse_ping_reply(parse_line(b"OK,PING,8123456*A475\n")) == 8123456  # type: ignore[arg-type]
    version = parse_version_reply(parse_line(b"OK,VER,1,origami-board/0.1.0*1176\n"))  # type: ignore[arg-type]
    assert version == VersionInfo(1, "origami-board/0.1.0")
    info = parse_info_reply(parse_line(b"OK,INFO,32,12,46,500,50*0948\n"))  # type: ignore[arg-type]
    assert info == BoardInfo(n_channels=32, n_heaters=12, max_rate_hz=46, watchdog_s=0.5, settle_s=50e-6)
    assert encode_reply(info.to_reply()) == b"OK,INFO,32,12,46,500,50*0948\n"
    assert parse_duty_reply(ok_reply("DUTY", 3, 250)) == (3, 0.25)
    assert parse_stream_reply(ok_reply("STREAM", 30)) == 30
    assert parse_watchdog_reply(ok_reply("WDT", 500)) == 0.5
    assert expect_reply(ok_reply("STOP"), "STOP") == Reply("STOP")
    # Later versions may append fields; the reader takes the ones it knows.
    newer = parse_line(encode_line("OK,INFO,64,12,24,500,50,extra"))
    assert parse_info_reply(newer).n_channels == 64  # type: ignore[arg-type]


def test_expect_reply_errors() -> None:
    rejected = parse_line(b"ERR,DUTY,channel,0-11*34A9\n")
    assert isinstance(rejected, Reply) and not rejected.ok
    with pytest.raises(CommandError, match="channel") as caught:
        parse_duty_reply(rejected)
    assert (caught.value.command, caught.value.code, caught.value.detail) == ("DUTY", "channel", "0-11")
    with pytest.raises(CommandError, match="checksum"):
        expect_reply(CommandError("?", "checksum").reply(), "PING")
    with pytest.raises(ValueError, match="PING"):
        expect_reply(ok_reply("STOP"), "PING")
    with pytest.raises(ValueError, match="Frame"):
        expect_reply(parse_line(WORKED_EXAMPLE), "PING")
    with pytest.raises(ValueError, match="STREAM"):
        expect_reply(CommandError("DUTY", "range", "0-1000").reply(), "STREAM")


def test_reply_and_event_validation() -> None:
    with pytest.raises(ValueError, match="fields"):
        Reply("PING", ("a,b",))
    with pytest.raises(ValueError, match="PING"):
        Reply("PING", ("x",))
    with pytest.raises(ValueError, match="command"):
        Reply("ping")
    with pytest.raises(ValueError, match="error"):
        Reply("PING", error="Bad")
    with pytest.raises(ValueError, match="BOOT"):
        Event("BOOT", 5, ("1",))
    with pytest.raises(ValueError, match="cause"):
        boot_event(5, "lightning")
    with pytest.raises(ValueError, match="timeout_s"):
        watchdog_event(5, 100.0)
    assert parse_line(encode_event(watchdog_event(9876543, 0.5))) == Event("WATCHDOG", 9876543, ("500",))
    assert Reply("?", error="overflow").command == "?"


def test_frame_validation() -> None:
    counts = np.array([120000, 120001], dtype=np.uint32)
    assert Frame(1, 2, counts).values == (120000, 120001)  # type: ignore[arg-type]
    assert type(Frame(1, 2, np.array([5])).values[0]) is int  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="seq"):
        Frame(65536, 0, (1,))
    with pytest.raises(ValueError, match="t_us"):
        Frame(0, -1, (1,))
    with pytest.raises(ValueError, match="channels"):
        Frame(0, 0, ())
    with pytest.raises(ValueError, match="channels"):
        Frame(0, 0, (1,) * (MAX_CHANNELS + 1))
    with pytest.raises(ValueError, match=r"values\[1\]"):
        Frame(0, 0, (1, VALUE_MAX + 1))
    with pytest.raises(ValueError, match=r"values\[0\]"):
        Frame(0, 0, (-3,))
    with pytest.raises(TypeError, match="integer"):
        Frame(0, 0, (1.5,))  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="integers"):
        Frame(0, 0, np.array([1.0]))  # type: ignore[arg-type]


# --- stream helpers -----------------------------------------------------------------------------------------


def test_line_splitter() -> None:
    splitter = LineSplitter()
    assert splitter.feed(b"OK,ST") == []
    assert splitter.pending == 5
    assert splitter.feed(b"OP*A708\nD,1") == [b"OK,STOP*A708\n"]
    assert splitter.feed(b"\n\n") == [b"D,1\n", b"\n"]
    assert splitter.feed(b"tail") == []
    assert splitter.flush() == b"tail" and splitter.pending == 0


def test_line_splitter_discards_overlong_lines_up_to_newline() -> None:
    splitter = LineSplitter()
    lines = splitter.feed(b"x" * 3000)
    assert lines == [b"x" * (MAX_LINE + 1)]
    assert splitter.pending == 0
    assert splitter.feed(b"yyy" * 10) == []
    assert splitter.feed(b"zz\nOK,STOP*A708\n") == [b"OK,STOP*A708\n"]
    exact = splitter.feed(b"q" * (MAX_LINE - 1) + b"\n" + b"r" * MAX_LINE + b"\n")
    assert [len(line) for line in exact] == [MAX_LINE, MAX_LINE + 1]
    with pytest.raises(ProtocolError, match="garbage"):
        parse_line(exact[1])


def test_sequence_tracker_counts_gaps_across_wrap() -> None:
    tracker = SequenceTracker()
    seqs = [65533, 65534, 65535, 0, 3, 4, 10]
    lost = [tracker.update(Frame(s, 0, (1,))) for s in seqs]
    assert lost == [0, 0, 0, 0, 2, 0, 5]
    assert (tracker.frames, tracker.gaps, tracker.missing, tracker.last_seq) == (7, 2, 7, 10)
    assert tracker.update(ok_reply("STOP")) == 0
    assert tracker.update(boot_event(100)) == 0
    assert tracker.last_seq is None
    assert tracker.update(Frame(0, 5, (1,))) == 0
    tracker.reset()
    assert tracker.update(Frame(500, 5, (1,))) == 0
    assert tracker.gaps == 2


# --- the module itself --------------------------------------------------------------------------------------


def test_public_names_exist() -> None:
    for name in protocol.__all__:
        assert hasattr(protocol, name), name
    assert len(set(protocol.__all__)) == len(protocol.__all__)


def test_docstring_examples() -> None:
    result = doctest.testmod(protocol, verbose=False)
    assert result.attempted > 0 and result.failed == 0
