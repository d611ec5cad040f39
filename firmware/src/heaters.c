#include "heaters.h"

#include <avr/io.h>

#include "config.h"
#include "heater_guard.h"

/*
 * Heater channel -> pin. Ordered by Arduino pin number, except D13 last: it also drives the on-board LED and
 * the stock bootloader blinks it after reset, so a board built with fewer heaters leaves it unused.
 */
typedef struct {
    volatile uint16_t *ocr;  /* compare register setting the duty */
    volatile uint8_t *tccra; /* holds the pin's COM bits, which connect the pin to the timer */
    uint8_t com_bit;         /* COMnx1: non-inverting PWM when set, pin follows PORT (low) when clear */
    volatile uint8_t *ddr;
    uint8_t pin;
} heater_pin;

static const heater_pin pins[12] = {
    {&OCR3B, &TCCR3A, COM3B1, &DDRE, PE4}, /* 0: D2 */
    {&OCR3C, &TCCR3A, COM3C1, &DDRE, PE5}, /* 1: D3 */
    {&OCR3A, &TCCR3A, COM3A1, &DDRE, PE3}, /* 2: D5 */
    {&OCR4A, &TCCR4A, COM4A1, &DDRH, PH3}, /* 3: D6 */
    {&OCR4B, &TCCR4A, COM4B1, &DDRH, PH4}, /* 4: D7 */
    {&OCR4C, &TCCR4A, COM4C1, &DDRH, PH5}, /* 5: D8 */
    {&OCR1A, &TCCR1A, COM1A1, &DDRB, PB5}, /* 6: D11 */
    {&OCR1B, &TCCR1A, COM1B1, &DDRB, PB6}, /* 7: D12 */
    {&OCR5C, &TCCR5A, COM5C1, &DDRL, PL5}, /* 8: D44 */
    {&OCR5B, &TCCR5A, COM5B1, &DDRL, PL4}, /* 9: D45 */
    {&OCR5A, &TCCR5A, COM5A1, &DDRL, PL3}, /* 10: D46 */
    {&OCR1C, &TCCR1A, COM1C1, &DDRB, PB7}, /* 11: D13 (LED) */
};

/* Fast PWM with TOP in ICRn (mode 14): the period is exact, and OCRnx updates take effect at period end. */
#define START_TIMER(n)                                                                                       \
    do {                                                                                                     \
        TCCR##n##A = _BV(WGM##n##1);                                                                         \
        TCCR##n##B = _BV(WGM##n##3) | _BV(WGM##n##2) | _BV(CS##n##1); /* prescaler 8 */                      \
        ICR##n = PWM_TOP;                                                                                    \
    } while (0)

void heaters_init(void) {
    /* PORT bits are 0 after reset, so a pin is low the moment it becomes an output and whenever its COM bits
     * are cleared: "off" never depends on the timer. */
    for (uint8_t ch = 0; ch < HEATER_COUNT; ch++) {
        *pins[ch].ddr |= (uint8_t)_BV(pins[ch].pin);
    }
    START_TIMER(1);
    START_TIMER(3);
    START_TIMER(4);
    START_TIMER(5);
}

void heaters_set(uint8_t channel, uint16_t permille) {
    const heater_pin *p = &pins[channel];
    if (permille == 0) {
        /* OCR = 0 would still give a one-tick pulse per period; disconnecting the pin gives a true zero. */
        *p->tccra &= (uint8_t)~_BV(p->com_bit);
        *p->ocr = 0;
        return;
    }
    /* High for OCR + 1 of TOP + 1 ticks; 1000 per-mille gives OCR = TOP, which fast PWM holds high. */
    *p->ocr = guard_compare_value(permille, PWM_TOP);
    *p->tccra |= (uint8_t)_BV(p->com_bit);
}

void heaters_all_off(void) {
    for (uint8_t ch = 0; ch < HEATER_COUNT; ch++) {
        heaters_set(ch, 0);
    }
}
