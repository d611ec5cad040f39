#include "scan.h"

#include <stdbool.h>

#include <avr/io.h>
#include <util/delay.h>

#include "config.h"
#include "proto.h"

#define SELECT_MASK 0x0Fu
#define ADC_FULL_SCALE 1023u

void scan_init(void) {
    /* All four muxes share the select lines, so one select setting exposes four channels at once. */
    PORTA &= (uint8_t)~SELECT_MASK;
    DDRA |= SELECT_MASK;

    DIDR0 = (uint8_t)((1u << MUX_COUNT) - 1u); /* no digital input buffers on the analogue pins: less noise */
    ADMUX = _BV(REFS0);                        /* AVcc reference: the bridge is excited from the same 5 V */
    ADCSRB = 0;
    ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0); /* prescaler 128 */
    /* The first conversion after enabling takes 25 ADC clocks and initialises the analogue circuitry. */
    ADCSRA |= _BV(ADSC);
    while (ADCSRA & _BV(ADSC)) {
    }
}

static uint16_t convert(void) {
    ADCSRA |= _BV(ADSC);
    while (ADCSRA & _BV(ADSC)) {
    }
    return ADC;
}

/* A sample at either rail means the front end clipped, so the sum would understate how far out it is. */
static uint32_t read_channel(uint8_t adc_channel) {
    ADMUX = (uint8_t)(_BV(REFS0) | adc_channel);
    uint16_t sum = 0;
    bool low = false, high = false;
    for (uint8_t k = 0; k < ADC_OVERSAMPLE; k++) {
        uint16_t sample = convert();
        low |= sample == 0;
        high |= sample == ADC_FULL_SCALE;
        sum += sample;
    }
    if (high) {
        return PROTO_VALUE_OVER;
    }
    if (low) {
        return PROTO_VALUE_UNDER;
    }
    /* Round to nearest: sum / (1024 * OVERSAMPLE) of the span, added to the span's bottom. */
    const uint32_t counts = 1024UL * ADC_OVERSAMPLE;
    return FRONTEND_R_MIN_MOHM + ((uint32_t)sum * FRONTEND_SPAN_MOHM + counts / 2u) / counts;
}

void scan_read(uint32_t *values) {
    for (uint8_t select = 0; select < 16u; select++) {
        PORTA = (uint8_t)((PORTA & (uint8_t)~SELECT_MASK) | select);
        _delay_us(MUX_SETTLE_US);
        for (uint8_t mux = 0; mux < MUX_COUNT; mux++) {
            values[mux * 16u + select] = read_channel(mux);
        }
    }
}

uint32_t scan_duration_us(void) {
    /* ~8 us per conversion of loop and arithmetic on top of the 13 ADC clocks. */
    const uint32_t per_channel = ADC_OVERSAMPLE * (ADC_CONVERSION_US + 8u);
    return 16u * (MUX_SETTLE_US + MUX_COUNT * per_channel);
}
