/*
 * Host unit tests of the heaters' safety logic (src/heater_guard.c), the same code the board runs, with the
 * real command parser (src/proto.c) in front of it. Plain C, no framework: every failed check prints
 * "FAIL <file>:<line>: <expression>", and the program prints "guard_check: <n> checks, <f> failed" and exits
 * 1 if any failed. tests/test_firmware.py builds it with `make guard-check` and runs it.
 *
 * Covered: heaters go off when no command arrives within the watchdog period, and only then; every line that
 * passes its checksum (a valid command, or one rejected after its checksum) refreshes it, damaged lines and
 * empty lines do not; the timeout follows WDT; the clock's wrap; a duty above the limit is clamped to it and
 * never gives more than an always-high PWM compare value. The board has no per-heater limit on continuous
 * on-time (docs/protocol.md specifies none; the host's controller enforces SafetyLimits.max_on_s).
 */
#include <stdio.h>
#include <string.h>

#include "heater_guard.h"
#include "proto.h"

static unsigned checks, failures;

#define CHECK(expr)                                                                                          \
    do {                                                                                                     \
        checks++;                                                                                            \
        if (!(expr)) {                                                                                       \
            failures++;                                                                                      \
            printf("FAIL %s:%d: %s\n", __FILE__, __LINE__, #expr);                                           \
        }                                                                                                    \
    } while (0)

static const uint16_t TOP = 1999u; /* the board's PWM_TOP at 16 MHz, 1 kHz, prescaler 8 */

/* What the board does with one received line at now_us: parse it, feed the guard, run DUTY/OFF/WDT. */
static proto_err receive(heater_guard *g, const char *line, uint32_t now_us) {
    proto_rx rx;
    proto_rx_init(&rx);
    proto_cmd cmd;
    proto_err err = PROTO_OK;
    bool ended = false;
    for (const char *c = line; *c != '\0'; c++) {
        ended = proto_rx_feed(&rx, (uint8_t)*c, false, &cmd, &err);
    }
    if (!ended) {
        return PROTO_OK; /* an empty line: no outcome at all */
    }
    guard_line(g, err, now_us);
    if (err == PROTO_OK && cmd.id == PROTO_CMD_DUTY && cmd.arg[0] < HEATER_COUNT) {
        guard_set_duty(g, (uint8_t)cmd.arg[0], (uint16_t)cmd.arg[1]);
    } else if (err == PROTO_OK && cmd.id == PROTO_CMD_OFF) {
        guard_all_off(g);
    } else if (err == PROTO_OK && cmd.id == PROTO_CMD_WDT) {
        g->watchdog_ms = (uint16_t)cmd.arg[0];
    }
    return err;
}

/* The first time in [from_us, to_us) at which the watchdog fires, polled every step_us; 0 if it does not. */
static uint32_t fires_at(heater_guard *g, uint32_t from_us, uint32_t to_us, uint32_t step_us) {
    for (uint32_t t = from_us; t - from_us < to_us - from_us; t += step_us) {
        if (guard_poll(g, t)) {
            return t;
        }
    }
    return 0;
}

static void test_boot_state(void) {
    heater_guard g;
    memset(&g, 0xA5, sizeof g);
    guard_init(&g, 1000);
    CHECK(!guard_any_on(&g));
    CHECK(g.watchdog_ms == WATCHDOG_DEFAULT_MS && WATCHDOG_DEFAULT_MS == 500u);
    for (unsigned ch = 0; ch < HEATER_COUNT; ch++) {
        CHECK(g.duty[ch] == 0);
    }
    CHECK(!guard_poll(&g, 10u * 1000u * 1000u)); /* nothing on: the watchdog has nothing to do */
}

static void test_heaters_off_without_commands(void) {
    heater_guard g;
    guard_init(&g, 0);
    CHECK(receive(&g, "DUTY,3,250*83F2\n", 100000) == PROTO_OK);
    CHECK(g.duty[3] == 250 && guard_any_on(&g));
    /* On just short of the timeout, off at it: polled every 100 us. */
    CHECK(!guard_poll(&g, 100000 + 499999));
    CHECK(g.duty[3] == 250);
    CHECK(guard_poll(&g, 100000 + 500000));
    CHECK(!guard_any_on(&g) && g.duty[3] == 0);
    /* It fires once, and heaters stay off until the next DUTY. */
    CHECK(!guard_poll(&g, 100000 + 600000));
    CHECK(!guard_any_on(&g));
    CHECK(receive(&g, "DUTY,3,250*83F2\n", 2000000) == PROTO_OK);
    CHECK(g.duty[3] == 250);
    CHECK(fires_at(&g, 2000000, 4000000, 100) == 2500000);
}

static void test_every_heater_goes_off(void) {
    heater_guard g;
    guard_init(&g, 0);
    for (uint8_t ch = 0; ch < HEATER_COUNT; ch++) {
        guard_set_duty(&g, ch, (uint16_t)(100u + ch));
    }
    CHECK(fires_at(&g, 0, 1000000, 1000) == 500000);
    for (unsigned ch = 0; ch < HEATER_COUNT; ch++) {
        CHECK(g.duty[ch] == 0);
    }
}

static void test_commands_refresh_it(void) {
    heater_guard g;
    guard_init(&g, 0);
    CHECK(receive(&g, "DUTY,0,250*6D20\n", 0) == PROTO_OK && g.duty[0] == 250);
    /* PING every 400 ms keeps the heater on for 4 s, polled every millisecond. */
    uint32_t t = 0;
    for (int i = 0; i < 10; i++) {
        CHECK(fires_at(&g, t, t + 400000, 1000) == 0);
        t += 400000;
        CHECK(receive(&g, "PING*6427\n", t) == PROTO_OK);
    }
    CHECK(g.duty[0] == 250);
    /* A line that passed its checksum but was then rejected still shows the host is alive. */
    CHECK(fires_at(&g, t, t + 400000, 1000) == 0);
    t += 400000;
    CHECK(receive(&g, "FOLD*BCB8\n", t) == PROTO_ERR_UNKNOWN);
    CHECK(fires_at(&g, t, t + 400000, 1000) == 0);
    t += 400000;
    CHECK(receive(&g, "STREAM,0*E299\n", t) == PROTO_ERR_RANGE);
    CHECK(fires_at(&g, t, t + 499000, 1000) == 0);
    CHECK(g.duty[0] == 250);
    t += 499000;
    CHECK(receive(&g, "PING*6427\n", t) == PROTO_OK);
    /* Damaged and empty lines do not: it fires 500 ms after that PING, through three of them. */
    const char *damaged[] = {"PING*0000\n", "\n", "PI\x01NG*6427\n"};
    const proto_err outcome[] = {PROTO_ERR_CHECKSUM, PROTO_OK, PROTO_ERR_FORMAT};
    for (int i = 0; i < 3; i++) {
        CHECK(fires_at(&g, t + 100000u * (uint32_t)i, t + 100000u * (uint32_t)(i + 1), 1000) == 0);
        CHECK(receive(&g, damaged[i], t + 100000u * (uint32_t)(i + 1)) == outcome[i]);
    }
    CHECK(fires_at(&g, t + 300000, t + 1000000, 1000) == t + 500000);
    CHECK(g.duty[0] == 0);
}

static void test_timeout_follows_wdt(void) {
    heater_guard g;
    guard_init(&g, 0);
    CHECK(receive(&g, "WDT,500*9777\n", 0) == PROTO_OK && g.watchdog_ms == 500);
    guard_set_duty(&g, 5, 400);
    char line[32];
    uint32_t timeouts[] = {20, 80, 60000};
    for (unsigned i = 0; i < sizeof timeouts / sizeof timeouts[0]; i++) {
        char body[16];
        snprintf(body, sizeof body, "WDT,%u", (unsigned)timeouts[i]);
        snprintf(line, sizeof line, "%s*%04X\n", body, proto_crc16(body, strlen(body)));
        uint32_t t0 = 10000000u * (i + 1u);
        CHECK(receive(&g, line, t0) == PROTO_OK && g.watchdog_ms == timeouts[i]);
        guard_set_duty(&g, 5, 400);
        CHECK(fires_at(&g, t0, t0 + timeouts[i] * 2000u, 100) == t0 + timeouts[i] * 1000u);
    }
}

static void test_clock_wrap(void) {
    heater_guard g;
    uint32_t start = 0xFFFFFFFFu - 200000u; /* the microsecond clock wraps 200 ms after this command */
    guard_init(&g, start);
    guard_set_duty(&g, 1, 500);
    CHECK(!guard_poll(&g, 0xFFFFFFFFu));
    CHECK(!guard_poll(&g, 299000u - 1u));
    CHECK(guard_poll(&g, 300000u - 1u)); /* start + 500 ms, past the wrap */
}

static void test_duty_limit(void) {
    heater_guard g;
    guard_init(&g, 0);
    CHECK(GUARD_DUTY_MAX == 1000u);
    CHECK(guard_set_duty(&g, 2, 1000) == 1000 && g.duty[2] == 1000);
    CHECK(guard_set_duty(&g, 2, 1001) == 1000 && g.duty[2] == 1000);
    CHECK(guard_set_duty(&g, 2, 65535) == 1000 && g.duty[2] == 1000);
    CHECK(guard_set_duty(&g, 2, 0) == 0 && !guard_any_on(&g));
    /* The parser refuses a duty above the limit outright, so the heater keeps its duty. */
    guard_set_duty(&g, 2, 400);
    char line[32];
    const char *body = "DUTY,2,1001";
    snprintf(line, sizeof line, "%s*%04X\n", body, proto_crc16(body, strlen(body)));
    CHECK(receive(&g, line, 1000) == PROTO_ERR_RANGE);
    CHECK(g.duty[2] == 400);

    /* PWM compare values: 1000 per-mille is TOP (fast PWM holds the pin high), 500 is half the period, and
     * nothing ever exceeds TOP; the value never decreases with the duty. */
    CHECK(guard_compare_value(1000, TOP) == TOP);
    CHECK(guard_compare_value(250, TOP) == 499);
    CHECK(guard_compare_value(500, TOP) == 999);
    CHECK(guard_compare_value(1, TOP) == 1);
    uint16_t previous = 0;
    unsigned over = 0, decreasing = 0;
    for (uint32_t permille = 0; permille <= 0xFFFFu; permille++) {
        uint16_t ocr = guard_compare_value((uint16_t)permille, TOP);
        over += ocr > TOP;
        decreasing += ocr < previous;
        previous = ocr;
    }
    CHECK(over == 0);
    CHECK(decreasing == 0);
    CHECK(guard_compare_value(1001, TOP) == TOP && guard_compare_value(0xFFFF, TOP) == TOP);
}

int main(void) {
    test_boot_state();
    test_heaters_off_without_commands();
    test_every_heater_goes_off();
    test_commands_refresh_it();
    test_timeout_follows_wdt();
    test_clock_wrap();
    test_duty_limit();
    printf("guard_check: %u checks, %u failed\n", checks, failures);
    return failures == 0 ? 0 : 1;
}
