/*
 * Host-side driver for the firmware's pure protocol logic (src/proto.c), so tests/test_firmware.py can check
 * it against the Python codec byte for byte. Reads one request per line on stdin and answers each with
 * exactly one line on stdout; binary data travels as hex so that no byte is ambiguous.
 *
 *   crc <hex>                     -> XXXX
 *   frame <seq> <t_us> <v>...     -> hex of the frame line (v: decimal, LO or HI), "none" if it did not fit
 *   line <tag> <field>...         -> hex of "<tag>,<field>,...*XXXX\n"
 *   feed <hex> [<lost index>]     -> one token per completed line, then "pending:<n>" (bytes awaiting a
 *                                    newline): "ok:NAME[:arg...]" for a good command, "err:<hex of the ERR
 *                                    line>" otherwise
 *   maxlen <count> <max value>    -> proto_frame_max_len(count, max value)
 */
/* strtok_r */
#define _POSIX_C_SOURCE 200809L

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "proto.h"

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

/* Decodes hex text into out; returns the byte count, or -1 on malformed input. */
static long from_hex(const char *text, unsigned char *out, size_t cap) {
    size_t n = strlen(text);
    if (n % 2 != 0 || n / 2 > cap) {
        return -1;
    }
    for (size_t i = 0; i < n / 2; i++) {
        int hi = hex_digit(text[2 * i]);
        int lo = hex_digit(text[2 * i + 1]);
        if (hi < 0 || lo < 0) {
            return -1;
        }
        out[i] = (unsigned char)(hi * 16 + lo);
    }
    return (long)(n / 2);
}

static void print_hex(const char *data, size_t len) {
    for (size_t i = 0; i < len; i++) {
        printf("%02x", (unsigned char)data[i]);
    }
}

static char *next_token(char **cursor) {
    return strtok_r(NULL, " \n", cursor);
}

static void do_crc(char **cursor) {
    static unsigned char data[8192];
    const char *hex = next_token(cursor);
    long n = from_hex(hex != NULL ? hex : "", data, sizeof data);
    if (n < 0) {
        printf("bad-request");
        return;
    }
    printf("%04X", proto_crc16(data, (size_t)n));
}

static void do_frame(char **cursor) {
    static uint32_t values[256];
    static char buf[PROTO_MAX_LINE];
    const char *seq = next_token(cursor);
    const char *t_us = next_token(cursor);
    if (seq == NULL || t_us == NULL) {
        printf("bad-request");
        return;
    }
    uint8_t count = 0;
    for (const char *tok = next_token(cursor); tok != NULL && count < 255; tok = next_token(cursor)) {
        if (strcmp(tok, "LO") == 0) {
            values[count++] = PROTO_VALUE_UNDER;
        } else if (strcmp(tok, "HI") == 0) {
            values[count++] = PROTO_VALUE_OVER;
        } else {
            values[count++] = (uint32_t)strtoul(tok, NULL, 10);
        }
    }
    size_t len = proto_format_frame(buf, sizeof buf, (uint16_t)strtoul(seq, NULL, 10),
                                    (uint32_t)strtoul(t_us, NULL, 10), values, count);
    if (len == 0) {
        printf("none");
    } else {
        print_hex(buf, len);
    }
}

static void do_line(char **cursor) {
    static char buf[PROTO_MAX_LINE];
    const char *tag = next_token(cursor);
    proto_line line;
    proto_line_begin(&line, buf, sizeof buf, tag != NULL ? tag : "");
    for (const char *tok = next_token(cursor); tok != NULL; tok = next_token(cursor)) {
        proto_line_str(&line, tok);
    }
    size_t len = proto_line_end(&line);
    print_hex(buf, len);
}

static void do_feed(char **cursor) {
    static unsigned char data[8192];
    const char *hex = next_token(cursor);
    const char *lost_at = next_token(cursor);
    long n = from_hex(hex != NULL ? hex : "", data, sizeof data);
    if (n < 0) {
        printf("bad-request");
        return;
    }
    long lost_index = lost_at != NULL ? strtol(lost_at, NULL, 10) : -1;
    proto_rx rx;
    proto_rx_init(&rx);
    for (long i = 0; i < n; i++) {
        proto_cmd cmd;
        proto_err err;
        if (!proto_rx_feed(&rx, data[i], i == lost_index, &cmd, &err)) {
            continue;
        }
        if (err == PROTO_OK) {
            printf("ok:%s", proto_cmd_name(cmd.id));
            for (uint8_t k = 0; k < cmd.argc; k++) {
                printf(":%lu", (unsigned long)cmd.arg[k]);
            }
        } else {
            char buf[128];
            size_t len = proto_format_error(buf, sizeof buf, &cmd, err);
            printf("err:");
            print_hex(buf, len);
        }
        printf(" ");
    }
    printf("pending:%u", (unsigned)rx.len);
}

static void do_maxlen(char **cursor) {
    const char *count = next_token(cursor);
    const char *max_value = next_token(cursor);
    if (count == NULL || max_value == NULL) {
        printf("bad-request");
        return;
    }
    uint8_t n = (uint8_t)strtoul(count, NULL, 10);
    printf("%zu", proto_frame_max_len(n, (uint32_t)strtoul(max_value, NULL, 10)));
}

int main(void) {
    static char request[65536];
    while (fgets(request, sizeof request, stdin) != NULL) {
        char *cursor = NULL;
        const char *verb = strtok_r(request, " \n", &cursor);
        if (verb == NULL) {
            printf("bad-request");
        } else if (strcmp(verb, "crc") == 0) {
            do_crc(&cursor);
        } else if (strcmp(verb, "frame") == 0) {
            do_frame(&cursor);
        } else if (strcmp(verb, "line") == 0) {
            do_line(&cursor);
        } else if (strcmp(verb, "feed") == 0) {
            do_feed(&cursor);
        } else if (strcmp(verb, "maxlen") == 0) {
            do_maxlen(&cursor);
        } else {
            printf("bad-request");
        }
        printf("\n");
        fflush(stdout);
    }
    return 0;
}
