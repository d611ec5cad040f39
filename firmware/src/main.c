/*
 * origami reference board firmware: scans strain-gauge bend sensors through CD74HC4067 multiplexers, drives
 * SMA heaters with PWM and speaks the line protocol of docs/protocol.md over USART0.
 *
 * One cooperative loop, no RTOS: receive commands, enforce the heater watchdog, emit a frame when one is due.
 * Interrupts only move bytes and count time, so every protocol decision is made here, in one place.
 */
#include <stdbool.h>
#include <stdint.h>

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>

#include "clock.h"
#include "config.h"
#include "heater_guard.h"
#include "heaters.h"
#include "proto.h"
#include "scan.h"
#include "uart.h"

/* Replies and events are short; this is the longest, the INFO reply, with room to spare. */
#define REPLY_MAX 96u

/*
 * MCUSR keeps the reset cause, and after a watchdog reset the watchdog keeps running at its shortest period,
 * so both must be dealt with before main(): the C runtime's .data/.bss set-up could outlast 16 ms.
 */
static uint8_t reset_flags __attribute__((section(".noinit")));

void early_init(void) __attribute__((naked, used, section(".init3")));
void early_init(void) {
    reset_flags = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

static proto_rx rx;
static uint32_t values[CHANNEL_COUNT];
static char frame_buf[PROTO_FRAME_MAX_LEN];

static uint16_t max_rate_hz;
static heater_guard guard;

static bool streaming;
static uint16_t stream_rate_hz;
static uint32_t stream_period_us;
static uint32_t next_frame_us;
static uint16_t seq;

static void send_line(proto_line *line) {
    size_t len = proto_line_end(line);
    if (len != 0) {
        uart_write(line->buf, len);
    }
}

static const char *reset_cause(uint8_t flags) {
    /* Most telling first: a watchdog or brown-out reset explains a lost heater state, power-on does not. */
    if (flags & _BV(WDRF)) {
        return "watchdog";
    }
    if (flags & _BV(BORF)) {
        return "brownout";
    }
    if (flags & _BV(PORF)) {
        return "power";
    }
    if (flags & _BV(EXTRF)) {
        return "external";
    }
    if (flags & _BV(JTRF)) {
        return "jtag";
    }
    return "unknown"; /* the bootloader may have cleared MCUSR already */
}

/* The stream rate must fit both the scan time (with a quarter for formatting and commands) and the link. */
static uint16_t compute_max_rate(void) {
    uint32_t scan_us = scan_duration_us();
    uint32_t by_scan = 1000000UL / (scan_us + scan_us / 4u);
    uint32_t bytes_per_s = BAUD / 10u; /* 8N1: ten bit times per byte */
    uint32_t by_link = bytes_per_s / proto_frame_max_len(CHANNEL_COUNT, FRONTEND_R_MAX_MOHM);
    uint32_t rate = by_scan < by_link ? by_scan : by_link;
    if (rate < PROTO_RATE_MIN) {
        rate = PROTO_RATE_MIN;
    }
    if (rate > PROTO_RATE_MAX) {
        rate = PROTO_RATE_MAX;
    }
    return (uint16_t)rate;
}

/* Runs a command that parsed cleanly; returns PROTO_OK after replying, or the error to report. */
static proto_err execute(proto_cmd *cmd) {
    char buf[REPLY_MAX];
    proto_line line;
    proto_line_begin(&line, buf, sizeof buf, "OK");
    proto_line_str(&line, proto_cmd_name(cmd->id));

    switch (cmd->id) {
    case PROTO_CMD_PING:
        proto_line_u32(&line, clock_micros());
        break;
    case PROTO_CMD_VER:
        proto_line_u32(&line, PROTO_VERSION);
        proto_line_str(&line, FIRMWARE_NAME "/" FIRMWARE_VERSION);
        break;
    case PROTO_CMD_INFO:
        proto_line_u32(&line, CHANNEL_COUNT);
        proto_line_u32(&line, HEATER_COUNT);
        proto_line_u32(&line, max_rate_hz);
        proto_line_u32(&line, guard.watchdog_ms);
        proto_line_u32(&line, MUX_SETTLE_US);
        break;
    case PROTO_CMD_DUTY:
        if (cmd->arg[0] >= HEATER_COUNT) {
            cmd->range_lo = 0;
            cmd->range_hi = HEATER_COUNT - 1u;
            return PROTO_ERR_CHANNEL;
        }
        heaters_set((uint8_t)cmd->arg[0],
                    guard_set_duty(&guard, (uint8_t)cmd->arg[0], (uint16_t)cmd->arg[1]));
        proto_line_u32(&line, cmd->arg[0]);
        proto_line_u32(&line, cmd->arg[1]);
        break;
    case PROTO_CMD_OFF:
        guard_all_off(&guard);
        heaters_all_off();
        break;
    case PROTO_CMD_STREAM:
        if (cmd->arg[0] > max_rate_hz) {
            cmd->range_lo = PROTO_RATE_MIN;
            cmd->range_hi = max_rate_hz;
            return PROTO_ERR_RANGE;
        }
        stream_rate_hz = (uint16_t)cmd->arg[0];
        stream_period_us = 1000000UL / stream_rate_hz;
        next_frame_us = clock_micros(); /* first frame right away */
        streaming = true;
        proto_line_u32(&line, stream_rate_hz);
        break;
    case PROTO_CMD_STOP:
        streaming = false;
        break;
    case PROTO_CMD_WDT:
        guard.watchdog_ms = (uint16_t)cmd->arg[0];
        proto_line_u32(&line, guard.watchdog_ms);
        break;
    case PROTO_CMD_NONE:
        return PROTO_ERR_UNKNOWN;
    }
    send_line(&line);
    return PROTO_OK;
}

static void service_commands(void) {
    /* Bounded, so a host that never stops sending cannot starve the watchdog and the stream. */
    for (uint8_t budget = 64; budget > 0; budget--) {
        uint16_t item;
        if (!uart_read(&item)) {
            return;
        }
        proto_cmd cmd;
        proto_err err;
        if (!proto_rx_feed(&rx, (uint8_t)item, (item & UART_LOST) != 0, &cmd, &err)) {
            continue;
        }
        guard_line(&guard, err, clock_micros());
        if (err == PROTO_OK) {
            err = execute(&cmd);
        }
        if (err != PROTO_OK) {
            char buf[REPLY_MAX];
            size_t len = proto_format_error(buf, sizeof buf, &cmd, err);
            uart_write(buf, len);
        }
    }
}

static void service_watchdog(void) {
    uint32_t now = clock_micros();
    if (guard_poll(&guard, now)) {
        heaters_all_off();
        char buf[REPLY_MAX];
        proto_line line;
        proto_line_begin(&line, buf, sizeof buf, "EV");
        proto_line_str(&line, "WATCHDOG");
        proto_line_u32(&line, now);
        proto_line_u32(&line, guard.watchdog_ms);
        send_line(&line);
    }
}

static void service_stream(void) {
    if (!streaming) {
        return;
    }
    uint32_t now = clock_micros();
    if ((int32_t)(now - next_frame_us) < 0) {
        return;
    }
    next_frame_us += stream_period_us;
    if ((int32_t)(now - next_frame_us) >= 0) {
        /* More than a period behind (a burst of commands): skip ahead rather than send a burst of frames. */
        next_frame_us = now + stream_period_us;
    }
    uint32_t t_us = clock_micros();
    scan_read(values);
    size_t len = proto_format_frame(frame_buf, sizeof frame_buf, seq, t_us, values, CHANNEL_COUNT);
    /* A frame that finds the link busy is dropped but keeps its sequence number, so the host sees the gap. */
    (void)uart_try_write(frame_buf, len);
    seq++;
}

int main(void) {
    heaters_init(); /* first: heater pins must be driven low before anything else can go wrong */
    clock_init();
    uart_init();
    scan_init();
    proto_rx_init(&rx);
    max_rate_hz = compute_max_rate();
    sei();
    /* Catches a firmware hang; a reset leaves every heater pin an input, held off by its gate pull-down. */
    wdt_enable(WDTO_250MS);

    char buf[REPLY_MAX];
    proto_line line;
    proto_line_begin(&line, buf, sizeof buf, "EV");
    proto_line_str(&line, "BOOT");
    proto_line_u32(&line, clock_micros());
    proto_line_u32(&line, PROTO_VERSION);
    proto_line_str(&line, reset_cause(reset_flags));
    send_line(&line);
    guard_init(&guard, clock_micros());

    for (;;) {
        wdt_reset();
        service_commands();
        service_watchdog();
        service_stream();
    }
}
