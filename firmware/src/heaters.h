/* SMA heater outputs: hardware PWM on the twelve output-compare pins of 16-bit timers 1, 3, 4 and 5. */
#ifndef ORIGAMI_HEATERS_H
#define ORIGAMI_HEATERS_H

#include <stdint.h>

/* Drives every heater pin low and starts the four timers at PWM_HZ. */
void heaters_init(void);

/* Duty in per-mille, 0..1000 (more counts as 1000); channel < HEATER_COUNT (checked by the caller). The
 * duties themselves, and the watchdog, are kept by heater_guard.c. */
void heaters_set(uint8_t channel, uint16_t permille);

void heaters_all_off(void);

#endif
