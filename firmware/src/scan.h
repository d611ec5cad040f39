/* Bend-sensor scan: CD74HC4067 select lines on PA0..PA3 (D22..D25), mux outputs on ADC0..ADC3 (A0..A3). */
#ifndef ORIGAMI_SCAN_H
#define ORIGAMI_SCAN_H

#include <stdint.h>

void scan_init(void);

/*
 * Reads every channel into values[0 .. CHANNEL_COUNT-1] in milliohms (or PROTO_VALUE_UNDER/OVER), channel
 * mux*16 + select. Blocks for the whole scan:
 * about 16 * (MUX_SETTLE_US + MUX_COUNT * ADC_OVERSAMPLE * 112 us).
 */
void scan_read(uint32_t *values);

/* Duration of one scan by the timing model above, for the maximum stream rate. */
uint32_t scan_duration_us(void);

#endif
