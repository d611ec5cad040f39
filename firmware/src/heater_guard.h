/*
 * The heaters' safety logic, kept free of AVR registers so that the host unit tests (test/guard_check.c) run
 * the very code the board runs: the duty limit, the duty -> PWM compare value, and the host-command watchdog
 * of docs/protocol.md section 8. heaters.c applies what it decides to the pins; main.c owns the one guard.
 */
#ifndef ORIGAMI_HEATER_GUARD_H
#define ORIGAMI_HEATER_GUARD_H

#include <stdbool.h>
#include <stdint.h>

#include "config.h"
#include "proto.h"

/* The highest duty the heaters are ever driven at, per-mille (1000: always on). */
#define GUARD_DUTY_MAX PROTO_DUTY_MAX

typedef struct {
    uint16_t duty[HEATER_COUNT]; /* per-mille, as applied to the pins */
    uint16_t watchdog_ms;        /* timeout of the host-command watchdog */
    uint32_t last_command_us;    /* when the last line that passed its checksum arrived */
} heater_guard;

/* Every heater at 0, the default watchdog timeout, and the watchdog fed at now_us (boot counts as contact). */
void guard_init(heater_guard *g, uint32_t now_us);

/* A command line ended with outcome err at now_us: one that passed its checksum feeds the watchdog. */
void guard_line(heater_guard *g, proto_err err, uint32_t now_us);

/* Sets one heater (channel < HEATER_COUNT, checked by the caller); returns the duty applied, at most
 * GUARD_DUTY_MAX whatever was asked. */
uint16_t guard_set_duty(heater_guard *g, uint8_t channel, uint16_t permille);

void guard_all_off(heater_guard *g);

bool guard_any_on(const heater_guard *g);

/* True when the watchdog fires at now_us: a heater is on and no line fed it for watchdog_ms. Then every
 * duty is already 0 here, and the caller turns the pins off and reports EV,WATCHDOG. Wrap-safe. */
bool guard_poll(heater_guard *g, uint32_t now_us);

/* The output-compare value for a duty with the timer at TOP: high for OCR + 1 of TOP + 1 ticks, so the
 * limit GUARD_DUTY_MAX gives TOP (always high). Duties above the limit give the limit's value. A duty of 0
 * must disconnect the pin instead (OCR = 0 still gives a one-tick pulse); this returns 0 for it. */
uint16_t guard_compare_value(uint16_t permille, uint16_t top);

#endif
