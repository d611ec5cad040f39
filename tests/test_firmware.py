"""The board firmware (firmware/) builds for the ATmega2560, and its protocol logic matches origami.protocol.

The AVR build needs Debian's gcc-avr, avr-libc and binutils-avr. Without them the build test skips locally and
fails in CI (the ``CI`` environment variable), where the firmware must build. The agreement tests compile the
firmware's AVR-free half (src/proto.c) with the host gcc into a small driver (test/host_check.c) and compare
it with the Python codec byte for byte. The heaters' safety logic (src/heater_guard.c) has host unit tests in
plain C (test/guard_check.c), run here. When simavr is installed (libsimavr-dev), the whole firmware also runs
on a simulated ATmega2560 (test/sim_board.c); those tests skip without it.
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from origami.protocol import (
    MAX_CHANNELS,
    MAX_COMMAND_LINE,
    OVER_RANGE,
    RESET_CAUSES,
    UNDER_RANGE,
    VALUE_MAX,
    BoardInfo,
    CommandError,
    Event,
    Frame,
    LineSplitter,
    Reply,
    SequenceTracker,
    VersionInfo,
    boot_event,
    cmd_info,
    cmd_ping,
    cmd_set_duty,
    cmd_stop,
    cmd_stream,
    cmd_version,
    cmd_watchdog,
    crc16,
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

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"
FLASH_BYTES = 256 * 1024
RAM_BYTES = 8 * 1024
STACK_RESERVE = 1024  # the stack shares the 8 KiB with .data and .bss; the deepest call chain needs far less

AVR_MISSING = "the AVR toolchain is missing: install gcc-avr avr-libc binutils-avr (Debian packages)"

# The worked example line of docs/protocol.md.
WORKED_EXAMPLE = (
    b"D,42,1234567,120000,120006,119994,120512,119488,120001,HI,120000,121080,118920,120003,119997,LO,"
    b"120000,120000,120010*4D9C\n"
)


def require_avr_toolchain() -> None:
    missing = [tool for tool in ("avr-gcc", "avr-objcopy", "avr-size", "make") if shutil.which(tool) is None]
    if missing:
        message = f"{AVR_MISSING} (missing: {', '.join(missing)})"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def make(*args: str) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(
        ["make", "-C", str(FIRMWARE), *args], capture_output=True, text=True, timeout=300, check=False
    )
    assert result.returncode == 0, f"make {' '.join(args)} failed:\n{result.stdout}\n{result.stderr}"
    return result


def section_sizes(elf: Path) -> tuple[int, int]:
    """(flash, ram) bytes from avr-size's Berkeley output: flash = text + data, ram = data + bss."""
    out = subprocess.run(["avr-size", str(elf)], capture_output=True, text=True, check=True).stdout
    text, data, bss = (int(word) for word in out.splitlines()[1].split()[:3])
    return text + data, data + bss


def check_intel_hex(path: Path) -> int:
    """Validates every record's checksum; returns the number of data bytes."""
    data_bytes = 0
    lines = path.read_text(encoding="ascii").split()
    assert lines[-1] == ":00000001FF", "the hex file must end with an end-of-file record"
    for line in lines:
        assert line.startswith(":")
        record = bytes.fromhex(line[1:])
        assert sum(record) % 256 == 0, f"bad checksum in {line}"
        assert record[0] == len(record) - 5
        if record[3] == 0:
            data_bytes += record[0]
    return data_bytes


@pytest.mark.parametrize(
    "config",
    [(), ("MUXES=4", "HEATERS=12"), ("MUXES=1", "HEATERS=11", "BAUD=250000")],
    ids=lambda config: " ".join(config) or "default",
)
def test_firmware_builds_and_fits(config: tuple[str, ...], tmp_path: Path) -> None:
    require_avr_toolchain()
    build = tmp_path / "build"
    result = make(f"BUILD={build}", *config)
    elf, hex_file = build / "origami_board.elf", build / "origami_board.hex"
    assert elf.is_file() and hex_file.is_file()
    assert "Program:" in result.stdout, "make should print the size"
    flash, ram = section_sizes(elf)
    assert 0 < flash <= FLASH_BYTES
    assert ram <= RAM_BYTES - STACK_RESERVE, f"{ram} bytes of static RAM leave too little stack"
    assert check_intel_hex(hex_file) == flash


def test_firmware_default_build_dir_is_ignored() -> None:
    assert "/build/" in (FIRMWARE / ".gitignore").read_text(encoding="utf-8")


# --- the host-compiled protocol logic -----------------------------------------------------------------------


def sanitizer_flags(tmp: Path) -> str:
    """ASan+UBSan flags when this gcc can build and run with them, else none (they only add checking)."""
    probe = tmp / "probe.c"
    probe.write_text("int main(void) { return 0; }\n", encoding="ascii")
    flags = "-fsanitize=address,undefined -fno-sanitize-recover=all"
    built = subprocess.run(["gcc", *flags.split(), str(probe), "-o", str(tmp / "probe")], capture_output=True)
    if built.returncode != 0 or subprocess.run([str(tmp / "probe")], capture_output=True).returncode != 0:
        return ""
    return flags


@pytest.fixture(scope="module")
def host_check(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[[str], str]]:
    """A running host_check driver: a function from one request line to its one answer line."""
    if shutil.which("gcc") is None or shutil.which("make") is None:
        pytest.skip("the host C compiler (gcc) or make is missing")
    build = tmp_path_factory.mktemp("host_check")
    make(f"BUILD={build}", f"HOST_SANITIZE={sanitizer_flags(build)}", "host-check")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=0:abort_on_error=1")
    proc = subprocess.Popen(
        [str(build / "host_check")],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        bufsize=1,
        env=env,
    )
    assert proc.stdin is not None and proc.stdout is not None
    stdin, stdout = proc.stdin, proc.stdout

    def ask(request: str) -> str:
        stdin.write(request + "\n")
        stdin.flush()
        answer = stdout.readline()
        assert answer.endswith("\n"), f"host_check died on {request!r} (exit {proc.poll()})"
        return answer.rstrip("\n")

    try:
        yield ask
    finally:
        stdin.close()
        status = proc.wait(timeout=10)
        stdout.close()
    assert status == 0, f"host_check exited with {status}"


def test_c_heater_guard_unit_tests(tmp_path: Path) -> None:
    """The heater watchdog and duty limit (src/heater_guard.c, with the real parser in front) pass their host
    unit tests (test/guard_check.c): off without commands, refreshed by every line that passes its checksum,
    the WDT timeout, the clock's wrap, the duty clamp and its PWM compare value."""
    if shutil.which("gcc") is None or shutil.which("make") is None:
        pytest.skip("the host C compiler (gcc) or make is missing")
    make(f"BUILD={tmp_path}", f"HOST_SANITIZE={sanitizer_flags(tmp_path)}", "guard-check")
    env = dict(os.environ, ASAN_OPTIONS="detect_leaks=0:abort_on_error=1")
    run = subprocess.run(
        [str(tmp_path / "guard_check")], capture_output=True, text=True, timeout=60, env=env, check=False
    )
    assert run.returncode == 0, f"guard_check exited with {run.returncode}:\n{run.stdout}\n{run.stderr}"
    summary = run.stdout.splitlines()[-1]
    checks = int(summary.split()[1])
    assert summary == f"guard_check: {checks} checks, 0 failed" and checks >= 90, run.stdout


FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

values_st = st.one_of(
    st.integers(0, VALUE_MAX), st.integers(110_000, 130_000), st.sampled_from([UNDER_RANGE, OVER_RANGE])
)
frames_st = st.builds(
    Frame,
    seq=st.integers(0, 65535),
    t_us=st.integers(0, 2**32 - 1),
    values=st.lists(values_st, min_size=1, max_size=MAX_CHANNELS).map(tuple),
)


def value_token(value: int) -> str:
    return {UNDER_RANGE: "LO", OVER_RANGE: "HI"}.get(value, str(value))


def c_frame(ask: Callable[[str], str], frame: Frame) -> bytes:
    answer = ask(f"frame {frame.seq} {frame.t_us} " + " ".join(map(value_token, frame.values)))
    return bytes.fromhex(answer)


def test_c_crc_check_value(host_check: Callable[[str], str]) -> None:
    assert host_check("crc " + b"123456789".hex()) == "29B1"
    assert host_check("crc ") == "FFFF"


@FUZZ
@given(st.binary(max_size=700))
def test_c_crc_matches_python(host_check: Callable[[str], str], data: bytes) -> None:
    assert int(host_check("crc " + data.hex()), 16) == crc16(data)


def test_c_formats_the_worked_example(host_check: Callable[[str], str]) -> None:
    values: tuple[int, ...] = (120000, 120006, 119994, 120512, 119488, 120001, OVER_RANGE, 120000)
    values += (121080, 118920, 120003, 119997, UNDER_RANGE, 120000, 120000, 120010)
    assert c_frame(host_check, Frame(42, 1234567, values)) == WORKED_EXAMPLE


@FUZZ
@given(frames_st)
def test_c_frames_match_python(host_check: Callable[[str], str], frame: Frame) -> None:
    assert c_frame(host_check, frame) == encode_frame(frame)


def test_c_frame_length_bound(host_check: Callable[[str], str]) -> None:
    widest = encode_frame(Frame(65535, 2**32 - 1, (VALUE_MAX,) * MAX_CHANNELS))
    assert int(host_check(f"maxlen {MAX_CHANNELS} {VALUE_MAX}")) == len(widest) == 664
    # The reference front end's widest value, 122096 mOhm, as the firmware uses it for its rate limit.
    board = encode_frame(Frame(65535, 2**32 - 1, (122096,) * 32))
    assert int(host_check("maxlen 32 122096")) == len(board)
    assert int(host_check("maxlen 3 5")) == len(encode_frame(Frame(65535, 2**32 - 1, (OVER_RANGE,) * 3)))


@pytest.mark.parametrize(
    "reply_line",
    [
        encode_reply(ok_reply("PING", 8123456)),
        encode_reply(ok_reply("VER", 1, "origami-board/0.1.0")),
        encode_reply(ok_reply("INFO", 32, 12, 46, 500, 50)),
        encode_reply(ok_reply("STOP")),
        encode_event(boot_event(1052, "brownout")),
        encode_event(watchdog_event(9876543, 0.5)),
    ],
)
def test_c_line_builder_matches_python(host_check: Callable[[str], str], reply_line: bytes) -> None:
    tag, *fields = reply_line[: reply_line.index(b"*")].decode().split(",")
    assert bytes.fromhex(host_check(f"line {tag} {' '.join(fields)}")) == reply_line


def python_feed(data: bytes) -> str:
    """What host_check's `feed` answers, computed with origami.protocol.parse_command."""
    *lines, rest = data.split(b"\n")
    tokens = []
    for line in lines:
        try:
            command = parse_command(line + b"\n")
        except CommandError as error:
            tokens.append("err:" + encode_reply(error.reply()).hex())
            continue
        if command is not None:
            tokens.append(":".join(["ok", command.name, *map(str, command.args)]))
    tokens.append(f"pending:{min(len(rest), MAX_COMMAND_LINE - 1)}")
    return " ".join(tokens)


def c_feed(ask: Callable[[str], str], data: bytes, lost_at: int | None = None) -> str:
    return ask(f"feed {data.hex()}" + ("" if lost_at is None else f" {lost_at}"))


VALID_COMMANDS = [
    cmd_ping(),
    cmd_info(),
    cmd_set_duty(3, 0.25),
    cmd_set_duty(11, 1.0),
    cmd_stream(30),
    cmd_watchdog(0.5),
    encode_line("DUTY,99,1001"),
    encode_line("WDT,7"),
    encode_line("STREAM,007"),
    encode_line("STOP,1"),
    encode_line("FOLD,1,2"),
]


def test_c_parser_known_cases(host_check: Callable[[str], str]) -> None:
    stream = b"".join(VALID_COMMANDS) + b"\n\r\n" + b"Z" * 100 + b"\nPING*6428\nPI\x01NG*6427\nDUTY,1"
    assert c_feed(host_check, stream) == python_feed(stream)
    answer = c_feed(host_check, cmd_set_duty(3, 0.25) + b"DUTY,12,250*E692\n")
    assert answer == "ok:DUTY:3:250 ok:DUTY:12:250 pending:0"
    assert c_feed(host_check, b"STREAM,0*" + b"%04X" % crc16(b"STREAM,0") + b"\n") == (
        "err:" + encode_reply(Reply("STREAM", ("1-1000",), error="range")).hex() + " pending:0"
    )


def test_c_reports_lost_bytes_as_overflow(host_check: Callable[[str], str]) -> None:
    stream = cmd_ping() + cmd_info() + cmd_ping()
    overflow = encode_reply(CommandError("?", "overflow").reply()).hex()
    # Bytes lost inside the second line, even just before its newline, spoil that line and no other.
    for lost_at in (len(cmd_ping()), len(cmd_ping()) + 2, len(cmd_ping() + cmd_info()) - 1):
        assert c_feed(host_check, stream, lost_at) == f"ok:PING err:{overflow} ok:PING pending:0"


command_bytes_st = st.lists(
    st.one_of(
        st.sampled_from(VALID_COMMANDS),
        st.binary(max_size=80),
        st.sampled_from([b"\n", b"\r\n", b"*", b",", b"0", b"\r"]),
    ),
    max_size=8,
).map(b"".join)


@FUZZ
@given(command_bytes_st)
def test_c_parser_matches_python_on_random_streams(host_check: Callable[[str], str], data: bytes) -> None:
    assert c_feed(host_check, data) == python_feed(data)


@FUZZ
@given(st.sampled_from(VALID_COMMANDS), st.data())
def test_c_parser_matches_python_on_mutated_commands(
    host_check: Callable[[str], str], line: bytes, data: st.DataObject
) -> None:
    buf = bytearray(line)
    for _ in range(data.draw(st.integers(1, 3))):
        pos = data.draw(st.integers(0, len(buf)))
        op = data.draw(st.sampled_from(["set", "insert", "delete"]))
        byte = data.draw(st.one_of(st.integers(0, 255), st.sampled_from(b"0123456789,*ABCDEF\r")))
        if op == "insert":
            buf.insert(pos, byte)
        elif pos < len(buf):
            if op == "set":
                buf[pos] = byte
            else:
                del buf[pos]
    assert c_feed(host_check, bytes(buf)) == python_feed(bytes(buf))


# --- the whole firmware on simavr (optional: needs libsimavr-dev) -------------------------------------------

# simavr 1.6 ignores the USART's double-speed bit, which 115200 baud needs at 16 MHz, so its link would run
# at half speed. The simulated board is built for 250000 baud, exact in normal mode, to keep time honest.
SIM_BAUD = 250_000
SIM_MAX_RATE_HZ = 52  # by scan time: 16 * (50 + 2 * 4 * 112) us plus a quarter

TCCR3A, OCR3B, COM3B1 = 0x90, 0x9A, 5
TCCR4A, ICR4, OCR4A, COM4A1 = 0xA0, 0xA6, 0xA8, 7


@pytest.fixture(scope="module")
def sim_build(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(sim_board runner, firmware ELF), built for the default board (2 muxes, 12 heaters) at SIM_BAUD."""
    require_avr_toolchain()
    if not Path("/usr/include/simavr/sim_avr.h").is_file() or shutil.which("gcc") is None:
        pytest.skip("simavr is not installed (Debian: apt-get install -y libsimavr-dev)")
    build = tmp_path_factory.mktemp("sim")
    make(f"BUILD={build}", f"BAUD={SIM_BAUD}", "all", "sim-board")
    return build / "sim_board", build / "origami_board.elf"


class SimBoard:
    """The firmware running on simavr, driven in simulated time; every line it sends must parse."""

    def __init__(self, runner: Path, elf: Path) -> None:
        self.proc = subprocess.Popen(
            [str(runner), str(elf), str(SIM_BAUD)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            bufsize=1,
        )
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self.stdin, self.stdout = self.proc.stdin, self.proc.stdout
        assert self.stdout.readline() == "ready\n"
        self.splitter = LineSplitter()
        self.log: list[Frame | Event | Reply] = []
        self.now_us = 0

    def ask(self, request: str) -> str:
        self.stdin.write(request + "\n")
        self.stdin.flush()
        answer = self.stdout.readline()
        assert answer.endswith("\n"), f"sim_board died on {request!r}"
        return answer.rstrip("\n")

    def run(self, us: int) -> list[Frame | Event | Reply]:
        """Advances simulated time; returns the lines the board sent meanwhile, decoded."""
        answer = self.ask(f"run {us}")
        assert not answer.startswith("stopped"), f"the simulated MCU {answer}"
        self.now_us = int(answer)
        received = bytes.fromhex(self.ask("read"))
        items = [parse_line(line, n_channels=32) for line in self.splitter.feed(received)]
        self.log += items
        return items

    def command(self, line: bytes, within_us: int = 100_000) -> Reply:
        self.ask(f"send {line.hex()}")
        for _ in range(within_us // 1000):
            replies = [item for item in self.run(1000) if isinstance(item, Reply)]
            if replies:
                assert len(replies) == 1
                return replies[0]
        raise AssertionError(f"no reply to {line!r} within {within_us} us")

    def volts(self, mux: int, select: int, millivolts: int) -> None:
        self.ask(f"volts {mux} {select} {millivolts}")

    def peek(self, addr: int) -> int:
        return int(self.ask(f"peek {addr}"))

    def peek16(self, addr: int) -> int:
        return int(self.ask(f"peek16 {addr}"))

    def close(self) -> None:
        self.stdin.close()
        self.proc.wait(timeout=10)
        self.stdout.close()


@pytest.fixture
def sim(sim_build: tuple[Path, Path]) -> Iterator[SimBoard]:
    board = SimBoard(*sim_build)
    try:
        board.run(20_000)  # past the firmware's start-up, as a host waits for BOOT
        yield board
    finally:
        board.close()


def test_sim_boots_and_identifies(sim: SimBoard) -> None:
    boot = sim.log[0]
    assert isinstance(boot, Event) and boot.name == "BOOT"
    assert boot.fields[0] == "1" and boot.fields[1] in RESET_CAUSES
    assert parse_version_reply(sim.command(cmd_version())) == VersionInfo(1, "origami-board/0.1.0")
    info = parse_info_reply(sim.command(cmd_info()))
    assert info == BoardInfo(32, 12, max_rate_hz=SIM_MAX_RATE_HZ, watchdog_s=0.5, settle_s=50e-6)
    # The board's microsecond clock keeps simulated time: pings sent 250 ms apart are stamped 250 ms apart.
    first_sent = sim.now_us
    first = parse_ping_reply(sim.command(cmd_ping()))
    sim.run(250_000)
    second_sent = sim.now_us
    second = parse_ping_reply(sim.command(cmd_ping()))
    assert abs((second - first) - (second_sent - first_sent)) <= 50


def expected_mohm(millivolts: int) -> float:
    """The reference front end: 0..5 V on the ADC spans 118000..122096 mOhm."""
    return 118_000 + 4096 * millivolts / 5000


def test_sim_streams_the_scanned_channels(sim: SimBoard) -> None:
    inputs = {(mux, sel): 500 + 250 * sel + 100 * mux for mux in range(2) for sel in range(16)}
    inputs[(1, 14)], inputs[(1, 15)] = 0, 5000  # a shorted and an open gauge
    for (mux, sel), mv in inputs.items():
        sim.volts(mux, sel, mv)
    assert parse_stream_reply(sim.command(cmd_stream(30))) == 30
    sim.run(400_000)
    assert expect_reply(sim.command(cmd_stop()), "STOP")
    stop_at = len(sim.log)
    sim.run(100_000)
    assert not any(isinstance(item, Frame) for item in sim.log[stop_at:]), "frames after OK,STOP"

    frames = [item for item in sim.log if isinstance(item, Frame)]
    assert len(frames) >= 12
    assert [f.seq for f in frames] == list(range(len(frames)))
    periods = [b.t_us - a.t_us for a, b in itertools.pairwise(frames[1:])]
    assert all(abs(p - 33_333) <= 200 for p in periods), periods
    for frame in frames:
        for (mux, sel), mv in inputs.items():
            value = frame.values[mux * 16 + sel]
            if mv == 0:
                assert value == UNDER_RANGE
            elif mv == 5000:
                assert value == OVER_RANGE
            else:
                assert abs(value - expected_mohm(mv)) <= 8, (mux, sel, value)


def test_sim_keeps_up_at_its_maximum_rate(sim: SimBoard) -> None:
    for mux in range(2):
        for sel in range(16):
            sim.volts(mux, sel, 2500 + 37 * sel)
    assert parse_stream_reply(sim.command(cmd_stream(SIM_MAX_RATE_HZ))) == SIM_MAX_RATE_HZ
    sim.run(600_000)
    tracker = SequenceTracker()
    frames = [item for item in sim.log if isinstance(item, Frame)]
    for frame in frames:
        tracker.update(frame)
    assert tracker.frames >= 30 and tracker.missing == 0


def test_sim_heater_pwm_and_watchdog(sim: SimBoard) -> None:
    assert parse_duty_reply(sim.command(cmd_set_duty(3, 0.25))) == (3, 0.25)
    assert parse_duty_reply(sim.command(cmd_set_duty(0, 1.0))) == (0, 1.0)
    assert sim.peek16(ICR4) == 1999, "1 kHz PWM: TOP 1999 at 2 MHz"
    assert sim.peek(TCCR4A) & (1 << COM4A1) and sim.peek16(OCR4A) == 499
    assert sim.peek(TCCR3A) & (1 << COM3B1) and sim.peek16(OCR3B) == 1999

    last_command_us = 0
    for _ in range(4):  # keepalives well inside the 500 ms timeout
        sim.run(200_000)
        last_command_us = parse_ping_reply(sim.command(cmd_ping()))
    assert not any(isinstance(item, Event) and item.name == "WATCHDOG" for item in sim.log)
    assert sim.peek(TCCR4A) & (1 << COM4A1)

    sim.run(800_000)
    trips = [item for item in sim.log if isinstance(item, Event) and item.name == "WATCHDOG"]
    assert len(trips) == 1 and trips[0].fields == ("500",)
    assert 495_000 <= trips[0].t_us - last_command_us <= 540_000
    assert not sim.peek(TCCR4A) & (1 << COM4A1) and sim.peek16(OCR4A) == 0
    assert not sim.peek(TCCR3A) & (1 << COM3B1)


def test_sim_rejects_bad_commands(sim: SimBoard) -> None:
    def error_of(line: bytes) -> tuple[str, str, tuple[str, ...]]:
        reply = sim.command(line)
        assert reply.error is not None, reply
        return reply.command, reply.error, reply.fields

    assert error_of(encode_line("DUTY,12,250")) == ("DUTY", "channel", ("0-11",))
    assert error_of(encode_line("DUTY,1,1001")) == ("DUTY", "range", ("0-1000",))
    assert error_of(encode_line(f"STREAM,{SIM_MAX_RATE_HZ + 1}")) == (
        "STREAM",
        "range",
        (f"1-{SIM_MAX_RATE_HZ}",),
    )
    assert error_of(b"PING*0000\n") == ("?", "checksum", ())
    assert error_of(b"\xff\xfe\n") == ("?", "format", ())
    assert error_of(b"A" * 100 + b"\n") == ("?", "too_long", ())
    assert error_of(encode_line("FOLD")) == ("?", "unknown", ())
    assert parse_watchdog_reply(sim.command(cmd_watchdog(0.1))) == 0.1
    assert parse_info_reply(sim.command(cmd_info())).watchdog_s == 0.1
    sim.command(cmd_set_duty(1, 0.5))
    sim.run(200_000)
    trips = [item for item in sim.log if isinstance(item, Event) and item.name == "WATCHDOG"]
    assert len(trips) == 1 and trips[0].fields == ("100",)
