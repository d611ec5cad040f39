/*
 * The serial line protocol of docs/protocol.md: CRC, command-line assembly and parsing, frame and reply
 * formatting.
 *
 * This half of the firmware is pure C11 with no AVR dependency, so the host test suite compiles the very same
 * source with gcc and checks it byte for byte against the Python codec (python/origami/protocol.py). Buffers
 * are length-counted, never NUL-terminated, because a line on the wire may contain any byte.
 */
#ifndef ORIGAMI_PROTO_H
#define ORIGAMI_PROTO_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define PROTO_VERSION 1u

#define PROTO_MAX_CHANNELS 64u
/* Longest board-to-host line the host accepts, terminator included. */
#define PROTO_MAX_LINE 1024u
/* Longest host-to-board command line, terminator (and a CR before it) included. */
#define PROTO_MAX_COMMAND_LINE 64u

/* Channel values are milliohms 0..PROTO_VALUE_MAX; two values above that range stand for the LO/HI tokens. */
#define PROTO_VALUE_MAX 999999999UL
#define PROTO_VALUE_UNDER 0xFFFFFFFEUL
#define PROTO_VALUE_OVER 0xFFFFFFFFUL

/* Protocol-level argument ranges; a board narrows the channel and rate ranges further (see INFO). */
#define PROTO_DUTY_MAX 1000u
#define PROTO_RATE_MIN 1u
#define PROTO_RATE_MAX 1000u
#define PROTO_WATCHDOG_MIN_MS 20u
#define PROTO_WATCHDOG_MAX_MS 60000u

/* "D,65535,4294967295," + 64 values of at most 9 digits with their commas + "*XXXX\n". */
#define PROTO_FRAME_MAX_LEN (19u + PROTO_MAX_CHANNELS * 10u - 1u + 6u)

typedef enum {
    PROTO_CMD_NONE = 0, /* not (yet) known: error replies name it "?" */
    PROTO_CMD_PING,
    PROTO_CMD_VER,
    PROTO_CMD_INFO,
    PROTO_CMD_DUTY,
    PROTO_CMD_OFF,
    PROTO_CMD_STREAM,
    PROTO_CMD_STOP,
    PROTO_CMD_WDT,
} proto_cmd_id;

/* Error codes of ERR replies, in the order the checks run. The first four mean the checksum failed. */
typedef enum {
    PROTO_OK = 0,
    PROTO_ERR_OVERFLOW, /* receive buffer overflow or UART framing error: bytes of this line were lost */
    PROTO_ERR_TOO_LONG, /* more than PROTO_MAX_COMMAND_LINE bytes */
    PROTO_ERR_FORMAT,   /* non-printable byte, or no single "*XXXX" suffix */
    PROTO_ERR_CHECKSUM, /* CRC mismatch */
    PROTO_ERR_UNKNOWN,  /* unknown command name */
    PROTO_ERR_ARITY,    /* wrong number of arguments */
    PROTO_ERR_NUMBER,   /* argument is not a canonical decimal u32 */
    PROTO_ERR_RANGE,    /* argument outside its range; the reply carries "lo-hi" */
    PROTO_ERR_CHANNEL,  /* heater channel not fitted on this board; the reply carries "lo-hi" */
} proto_err;

typedef struct {
    proto_cmd_id id;
    uint8_t argc;
    uint32_t arg[2];
    /* Allowed range, filled in for PROTO_ERR_RANGE and PROTO_ERR_CHANNEL so the reply can state it. */
    uint32_t range_lo;
    uint32_t range_hi;
} proto_cmd;

/* CRC-16/CCITT-FALSE: polynomial 0x1021, initial value 0xFFFF, no reflection, no final XOR. */
uint16_t proto_crc16_update(uint16_t crc, uint8_t byte);
uint16_t proto_crc16(const void *data, size_t len);

const char *proto_cmd_name(proto_cmd_id id);
const char *proto_err_name(proto_err err);

/* True when a line with this outcome passed its checksum, so it proves the host is alive. */
bool proto_checksum_passed(proto_err err);

/*
 * Parses one command line without its terminator (a trailing CR already removed). On any outcome other than
 * PROTO_OK, cmd->id still names the command when it was recognised, for the error reply.
 */
proto_err proto_parse_command(const char *line, size_t len, proto_cmd *cmd);

/* Collects received bytes into command lines and discards overlong or damaged ones up to their newline. */
typedef struct {
    char buf[PROTO_MAX_COMMAND_LINE - 1u];
    uint8_t len;
    bool too_long;
    bool lost;
} proto_rx;

void proto_rx_init(proto_rx *rx);

/*
 * Feeds one received byte; `lost` says bytes were dropped just before it. Returns true when a non-empty line
 * ended, with *err its outcome and *cmd the parsed command; empty lines are ignored silently.
 */
bool proto_rx_feed(proto_rx *rx, uint8_t byte, bool lost, proto_cmd *cmd, proto_err *err);

/* Builds one "<tag>,<field>,...*XXXX\n" line in a caller's buffer; overflow is sticky, reported at end. */
typedef struct {
    char *buf;
    size_t cap;
    size_t len;
    bool overflow;
} proto_line;

void proto_line_begin(proto_line *line, char *buf, size_t cap, const char *tag);
void proto_line_str(proto_line *line, const char *field);
void proto_line_u32(proto_line *line, uint32_t value);
/* A channel value: decimal milliohms, or LO / HI for PROTO_VALUE_UNDER / PROTO_VALUE_OVER. */
void proto_line_value(proto_line *line, uint32_t value);
/* Appends "*XXXX\n"; returns the line's length, or 0 when it did not fit. */
size_t proto_line_end(proto_line *line);

size_t proto_format_frame(char *buf, size_t cap, uint16_t seq, uint32_t t_us, const uint32_t *values,
                          uint8_t count);

/* "ERR,<cmd>,<code>" plus ",lo-hi" for range and channel errors. */
size_t proto_format_error(char *buf, size_t cap, const proto_cmd *cmd, proto_err err);

/* Longest frame line of `count` channels whose values never exceed max_value (sentinels aside). */
size_t proto_frame_max_len(uint8_t count, uint32_t max_value);

#endif
