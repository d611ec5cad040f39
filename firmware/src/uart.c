#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#include "config.h"

/*
 * Normal or double-speed mode, whichever gets closer to BAUD; normal wins a tie, because it samples each bit
 * more often and so tolerates more noise. At 16 MHz, 115200 baud needs double speed (2.1 % fast, against
 * -3.5 % in normal mode); 250000, 500000 and 1000000 baud are exact in normal mode.
 */
#define UBRR_1X ((F_CPU + 8UL * BAUD) / (16UL * BAUD) - 1UL)
#define UBRR_2X ((F_CPU + 4UL * BAUD) / (8UL * BAUD) - 1UL)
#define ACTUAL_1X (F_CPU / (16UL * (UBRR_1X + 1UL)))
#define ACTUAL_2X (F_CPU / (8UL * (UBRR_2X + 1UL)))
/* Deviation from BAUD in units of 0.01 %. */
#define DEVIATION(actual)                                                                                    \
    ((actual) > BAUD ? ((actual) - BAUD) * 10000UL / BAUD : (BAUD - (actual)) * 10000UL / BAUD)
#if DEVIATION(ACTUAL_1X) <= DEVIATION(ACTUAL_2X)
#define USE_2X 0
#define UBRR_VALUE UBRR_1X
#define BAUD_DEVIATION DEVIATION(ACTUAL_1X)
#else
#define USE_2X 1
#define UBRR_VALUE UBRR_2X
#define BAUD_DEVIATION DEVIATION(ACTUAL_2X)
#endif
_Static_assert(BAUD_DEVIATION <= 250, "BAUD is more than 2.5 % off what F_CPU can generate");

/*
 * The receive ring holds 256 items so the bytes arriving during the longest scan (~30 ms, ~350 bytes at
 * 115200 baud if the host sent without pause) mostly fit; items are 16 bits to carry the UART_LOST flag.
 * The transmit ring holds two of the longest frames of a four-mux board, so a frame can be queued while the
 * previous one is still going out.
 */
#define RX_SIZE 256u
#define TX_SIZE 1024u
_Static_assert((TX_SIZE & (TX_SIZE - 1u)) == 0, "TX_SIZE must be a power of two");

static volatile uint16_t rx_ring[RX_SIZE];
static volatile uint8_t rx_head, rx_tail; /* 8-bit indices wrap exactly at RX_SIZE */
static volatile bool rx_dropped;

static volatile uint8_t tx_ring[TX_SIZE];
static volatile uint16_t tx_head, tx_tail;

ISR(USART0_RX_vect) {
    uint8_t status = UCSR0A;
    uint8_t byte = UDR0;
    uint16_t item = byte;
    if (rx_dropped || (status & (_BV(FE0) | _BV(DOR0)))) {
        item |= UART_LOST;
    }
    uint8_t next = (uint8_t)(rx_head + 1u);
    if (next == rx_tail) {
        rx_dropped = true; /* flag the next byte that fits, so the damaged line is rejected as a whole */
        return;
    }
    rx_ring[rx_head] = item;
    rx_head = next;
    rx_dropped = false;
}

ISR(USART0_UDRE_vect) {
    if (tx_head == tx_tail) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_ring[tx_tail];
    tx_tail = (tx_tail + 1u) & (TX_SIZE - 1u);
}

void uart_init(void) {
    UBRR0 = (uint16_t)UBRR_VALUE;
    UCSR0A = USE_2X ? _BV(U2X0) : 0;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

bool uart_read(uint16_t *item) {
    if (rx_head == rx_tail) {
        return false;
    }
    *item = rx_ring[rx_tail];
    rx_tail = (uint8_t)(rx_tail + 1u);
    return true;
}

static uint16_t tx_free(void) {
    uint16_t head, tail;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        head = tx_head;
        tail = tx_tail;
    }
    /* One slot stays empty so that head == tail always means "empty". */
    return (uint16_t)((tail - head - 1u) & (TX_SIZE - 1u));
}

static void tx_put(uint8_t byte) {
    /* Only the main loop moves tx_head, so it may be read and written here without masking interrupts. */
    uint16_t head = tx_head;
    tx_ring[head] = byte;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        tx_head = (head + 1u) & (TX_SIZE - 1u);
    }
}

void uart_write(const char *data, size_t len) {
    for (size_t i = 0; i < len; i++) {
        while (tx_free() == 0) {
            UCSR0B |= _BV(UDRIE0);
            wdt_reset(); /* the link drains on its own; waiting for it is not a hang */
        }
        tx_put((uint8_t)data[i]);
    }
    UCSR0B |= _BV(UDRIE0);
}

bool uart_try_write(const char *data, size_t len) {
    if (tx_free() < len) {
        return false;
    }
    for (size_t i = 0; i < len; i++) {
        tx_put((uint8_t)data[i]);
    }
    UCSR0B |= _BV(UDRIE0);
    return true;
}
