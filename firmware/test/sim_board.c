/*
 * Runs the real firmware ELF on simavr's ATmega2560 model, with the board's multiplexers modelled, so that
 * tests/test_firmware.py can exercise the whole firmware (UART, scan, PWM registers, watchdog) without
 * hardware.
 * Optional: it needs Debian's libsimavr-dev. One request per stdin line, one answer line each:
 *
 *   send <hex>                  queue bytes for the board's RX pin, paced at the line's byte time
 *   run <us>                    advance simulated time             -> "<now_us>", or "stopped <state>"
 *   read                        bytes the board sent since the last read, as hex ("" when none)
 *   volts <mux> <select> <mV>   input voltage of one sensor channel, seen while the mux selects it
 *   peek <addr>                 one byte of data space (I/O registers included), decimal
 *   peek16 <addr>               a 16-bit register pair, low byte at addr, decimal
 *
 * It prints "ready" once the firmware is loaded; simavr's own messages go to stderr.
 */
#define _POSIX_C_SOURCE 200809L

#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <avr_adc.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_irq.h>

#define F_CPU 16000000u
#define PORTA_ADDR 0x22u
#define SELECT_MASK 0x0Fu

static avr_t *avr;
static avr_irq_t *uart_in;
static avr_irq_t *adc_in;

static uint8_t rx_queue[65536];
static size_t rx_head, rx_tail;
static avr_cycle_count_t next_rx_cycle;
static avr_cycle_count_t byte_cycles;

static uint8_t tx_seen[1 << 20];
static size_t tx_len;

static uint32_t millivolts[4][16];

static void on_uart_out(avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    if (tx_len < sizeof tx_seen) {
        tx_seen[tx_len++] = (uint8_t)value;
    }
}

/* At each conversion start, present the voltage of the channel the select lines (PORTA) pick on that mux. */
static void on_adc_trigger(avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    union {
        avr_adc_mux_t mux;
        uint32_t raw;
    } u = {.raw = value};
    if (u.mux.kind != ADC_MUX_SINGLE || u.mux.src > 3) {
        return;
    }
    uint8_t select = avr->data[PORTA_ADDR] & SELECT_MASK;
    avr_raise_irq(adc_in + u.mux.src, millivolts[u.mux.src][select]);
}

static void log_to_stderr(avr_t *sim, const int level, const char *format, va_list ap) {
    (void)sim;
    if (level <= LOG_WARNING) {
        vfprintf(stderr, format, ap);
    }
}

static int hex_digit(char c) {
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

static const char *run_for(unsigned long us) {
    avr_cycle_count_t end = avr->cycle + (avr_cycle_count_t)us * (F_CPU / 1000000u);
    while (avr->cycle < end) {
        if (rx_head != rx_tail && avr->cycle >= next_rx_cycle) {
            avr_raise_irq(uart_in, rx_queue[rx_tail]);
            rx_tail = (rx_tail + 1) % sizeof rx_queue;
            next_rx_cycle = avr->cycle + byte_cycles;
        }
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            return state == cpu_Done ? "done" : "crashed";
        }
    }
    return NULL;
}

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: %s firmware.elf baud\n", argv[0]);
        return 2;
    }
    avr_global_logger_set(log_to_stderr);
    elf_firmware_t firmware;
    memset(&firmware, 0, sizeof firmware);
    if (elf_read_firmware(argv[1], &firmware) != 0) {
        fprintf(stderr, "cannot read %s\n", argv[1]);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega2560");
    if (avr == NULL) {
        fprintf(stderr, "simavr has no atmega2560\n");
        return 2;
    }
    avr_init(avr);
    avr->frequency = F_CPU;
    avr->vcc = avr->avcc = avr->aref = 5000;
    avr_load_firmware(avr, &firmware);
    byte_cycles = (avr_cycle_count_t)(F_CPU * 10ull / strtoul(argv[2], NULL, 10));

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_t *uart_out = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT);
    avr_irq_register_notify(uart_out, on_uart_out, NULL);
    adc_in = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
    avr_irq_t *adc_trigger = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_OUT_TRIGGER);
    avr_irq_register_notify(adc_trigger, on_adc_trigger, NULL);

    printf("ready\n");
    fflush(stdout);

    static char request[1 << 17];
    while (fgets(request, sizeof request, stdin) != NULL) {
        char *cursor = NULL;
        const char *verb = strtok_r(request, " \n", &cursor);
        const char *a = strtok_r(NULL, " \n", &cursor);
        const char *b = strtok_r(NULL, " \n", &cursor);
        const char *c = strtok_r(NULL, " \n", &cursor);
        if (verb == NULL) {
            printf("bad-request");
        } else if (strcmp(verb, "send") == 0 && a != NULL) {
            for (size_t i = 0; a[i] != '\0' && a[i + 1] != '\0'; i += 2) {
                rx_queue[rx_head] = (uint8_t)(hex_digit(a[i]) * 16 + hex_digit(a[i + 1]));
                rx_head = (rx_head + 1) % sizeof rx_queue;
            }
            printf("queued");
        } else if (strcmp(verb, "run") == 0 && a != NULL) {
            const char *stopped = run_for(strtoul(a, NULL, 10));
            if (stopped != NULL) {
                printf("stopped %s", stopped);
            } else {
                printf("%llu", (unsigned long long)(avr->cycle / (F_CPU / 1000000u)));
            }
        } else if (strcmp(verb, "read") == 0) {
            for (size_t i = 0; i < tx_len; i++) {
                printf("%02x", tx_seen[i]);
            }
            tx_len = 0;
        } else if (strcmp(verb, "volts") == 0 && c != NULL) {
            unsigned long mux = strtoul(a, NULL, 10) & 3u, select = strtoul(b, NULL, 10) & 15u;
            millivolts[mux][select] = (uint32_t)strtoul(c, NULL, 10);
            printf("set");
        } else if (strcmp(verb, "peek") == 0 && a != NULL) {
            printf("%u", avr->data[strtoul(a, NULL, 0)]);
        } else if (strcmp(verb, "peek16") == 0 && a != NULL) {
            unsigned long addr = strtoul(a, NULL, 0);
            printf("%u", avr->data[addr] | (avr->data[addr + 1] << 8));
        } else {
            printf("bad-request");
        }
        printf("\n");
        fflush(stdout);
    }
    avr_terminate(avr);
    return 0;
}
