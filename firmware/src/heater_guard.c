#include "heater_guard.h"

void guard_init(heater_guard *g, uint32_t now_us) {
    guard_all_off(g);
    g->watchdog_ms = WATCHDOG_DEFAULT_MS;
    g->last_command_us = now_us;
}

void guard_line(heater_guard *g, proto_err err, uint32_t now_us) {
    /* Any line that passed its checksum shows the host is alive, even if it is then rejected. */
    if (proto_checksum_passed(err)) {
        g->last_command_us = now_us;
    }
}

uint16_t guard_set_duty(heater_guard *g, uint8_t channel, uint16_t permille) {
    if (permille > GUARD_DUTY_MAX) {
        permille = GUARD_DUTY_MAX;
    }
    g->duty[channel] = permille;
    return permille;
}

void guard_all_off(heater_guard *g) {
    for (uint8_t ch = 0; ch < HEATER_COUNT; ch++) {
        g->duty[ch] = 0;
    }
}

bool guard_any_on(const heater_guard *g) {
    for (uint8_t ch = 0; ch < HEATER_COUNT; ch++) {
        if (g->duty[ch] != 0) {
            return true;
        }
    }
    return false;
}

bool guard_poll(heater_guard *g, uint32_t now_us) {
    /* Unsigned subtraction is wrap-safe; heaters can only be on within one timeout of a command, far less
     * than the 71-minute wrap of the microsecond clock. */
    if (!guard_any_on(g) || now_us - g->last_command_us < (uint32_t)g->watchdog_ms * 1000UL) {
        return false;
    }
    guard_all_off(g);
    return true;
}

uint16_t guard_compare_value(uint16_t permille, uint16_t top) {
    if (permille > GUARD_DUTY_MAX) {
        permille = GUARD_DUTY_MAX;
    }
    uint32_t high_ticks = ((uint32_t)top + 1u) * permille / GUARD_DUTY_MAX;
    return (uint16_t)(high_ticks > 0 ? high_ticks - 1u : 0u);
}
