/*
 * Board configuration of the reference firmware: clock, link, multiplexers, front end, heaters.
 *
 * The Makefile passes F_CPU, BAUD, MUX_COUNT and HEATER_COUNT; everything else is fixed by the reference
 * hardware described in docs/protocol.md ("Reference board").
 */
#ifndef ORIGAMI_CONFIG_H
#define ORIGAMI_CONFIG_H

#ifndef F_CPU
#define F_CPU 16000000UL
#endif

#ifndef BAUD
#define BAUD 115200UL
#endif

/* Number of CD74HC4067 multiplexers fitted (1..4); each adds 16 sensor channels. */
#ifndef MUX_COUNT
#define MUX_COUNT 2
#endif

/* Number of SMA heater outputs (1..12), taken in the order of the pin table in heaters.c. */
#ifndef HEATER_COUNT
#define HEATER_COUNT 12
#endif

#define FIRMWARE_NAME "origami-board"
#ifndef FIRMWARE_VERSION
#define FIRMWARE_VERSION "0.1.0"
#endif

#define CHANNEL_COUNT (16u * MUX_COUNT)

/*
 * Time between changing the mux select lines and the first conversion. The CD74HC4067 itself switches in well
 * under 1 us; what needs the time is the front end behind it (bridge, instrumentation amplifier and its RC
 * anti-alias filter), which must settle to below one LSB after jumping from the previous gauge.
 */
#define MUX_SETTLE_US 50u

/* Conversions summed per channel: four 10-bit samples give one 12-bit reading and average out ADC noise. */
#define ADC_OVERSAMPLE 4u

/* ADC clock prescaler 128: 125 kHz at 16 MHz, inside the 50-200 kHz band where the ADC keeps 10 bits. */
#define ADC_PRESCALER 128u
#define ADC_CONVERSION_US ((13UL * ADC_PRESCALER * 1000000UL) / F_CPU)

/*
 * Analogue front end: each mux output feeds a quarter bridge and instrumentation amplifier whose output spans
 * the ADC's 0..5 V, linearly, for gauge resistances FRONTEND_R_MIN_MOHM .. + FRONTEND_SPAN_MOHM.
 * With a 4096 mOhm span and 4x oversampling one summed LSB is exactly 1 mOhm, the paper's resolution.
 * A reading at either rail is reported as LO or HI, never as a number.
 */
#define FRONTEND_R_MIN_MOHM 118000UL
#define FRONTEND_SPAN_MOHM 4096UL
#define FRONTEND_R_MAX_MOHM (FRONTEND_R_MIN_MOHM + FRONTEND_SPAN_MOHM)

/* SMA heater PWM: 1 kHz is far above the wire's thermal bandwidth and slow enough for simple gate drive. */
#define PWM_HZ 1000UL
#define PWM_PRESCALER 8UL
#define PWM_TOP ((uint16_t)(F_CPU / PWM_PRESCALER / PWM_HZ - 1UL))

/* Host-command watchdog default: heaters go off when no valid command arrived for this long. */
#define WATCHDOG_DEFAULT_MS 500u

#if MUX_COUNT < 1 || MUX_COUNT > 4
#error "MUX_COUNT must be 1..4"
#endif
#if HEATER_COUNT < 1 || HEATER_COUNT > 12
#error "HEATER_COUNT must be 1..12"
#endif

#endif
