/* Free-running microsecond clock on timer 0 (timers 1, 3, 4 and 5 are busy with heater PWM). */
#ifndef ORIGAMI_CLOCK_H
#define ORIGAMI_CLOCK_H

#include <stdint.h>

void clock_init(void);

/* Microseconds since boot, 4 us resolution, wrapping every 2^32 us (about 71.6 minutes). */
uint32_t clock_micros(void);

#endif
