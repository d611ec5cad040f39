/* USART0 (D0/D1, wired to the Mega's USB bridge) with interrupt-driven receive and transmit ring buffers. */
#ifndef ORIGAMI_UART_H
#define ORIGAMI_UART_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Flag in a received item: bytes were lost just before it (ring full, or a UART framing/overrun error). */
#define UART_LOST 0x100u

void uart_init(void);

/* Takes the next received item (byte in the low 8 bits, UART_LOST flag); false when nothing is waiting. */
bool uart_read(uint16_t *item);

/* Queues the bytes, waiting for room; for replies and events, which must not be lost. */
void uart_write(const char *data, size_t len);

/* Queues the bytes only if they all fit now; for stream frames, which are dropped rather than delayed. */
bool uart_try_write(const char *data, size_t len);

#endif
