#include "clock.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "config.h"

/* Prescaler 64 at 16 MHz: one tick is 4 us and the 8-bit counter overflows every 1024 us. */
#if F_CPU != 16000000UL
#error "clock.c assumes a 16 MHz clock (4 us per timer 0 tick)"
#endif

static volatile uint32_t overflows;

ISR(TIMER0_OVF_vect) {
    overflows++;
}

void clock_init(void) {
    TCCR0A = 0; /* normal mode; OC0A/OC0B stay disconnected, so D13 remains free for heater PWM */
    TCCR0B = _BV(CS01) | _BV(CS00);
    TIMSK0 = _BV(TOIE0);
}

uint32_t clock_micros(void) {
    uint8_t sreg = SREG;
    cli();
    uint32_t count = overflows;
    uint8_t ticks = TCNT0;
    /* The counter may have wrapped after interrupts were masked: count that overflow here. */
    if ((TIFR0 & _BV(TOV0)) && ticks < 255) {
        count++;
    }
    SREG = sreg;
    return (count << 10) | ((uint32_t)ticks << 2);
}
