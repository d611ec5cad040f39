/*
 * Pure protocol logic; see proto.h. No libc beyond the freestanding headers: snprintf alone would cost the
 * AVR more flash than this whole file, and the frame path runs at the stream rate.
 */
#include "proto.h"

/*
 * Byte-at-a-time form of the MSB-first 0x1021 division: the four shift/XOR steps are the polynomial's terms
 * (x^12, x^5, 1) applied to the incoming byte at once, about 20 AVR cycles against ~100 for the bit loop and
 * without a 512-byte table.
 */
uint16_t proto_crc16_update(uint16_t crc, uint8_t byte) {
    crc = (uint16_t)((crc >> 8) | (crc << 8));
    crc ^= byte;
    crc ^= (uint16_t)((crc & 0xFFu) >> 4);
    crc ^= (uint16_t)(crc << 12);
    crc ^= (uint16_t)((crc & 0xFFu) << 5);
    return crc;
}

uint16_t proto_crc16(const void *data, size_t len) {
    const uint8_t *bytes = data;
    uint16_t crc = 0xFFFFu;
    for (size_t i = 0; i < len; i++) {
        crc = proto_crc16_update(crc, bytes[i]);
    }
    return crc;
}

/* Indexed by proto_cmd_id: the wire name and the number of arguments. */
static const struct {
    const char *name;
    uint8_t argc;
} commands[] = {
    [PROTO_CMD_NONE] = {"?", 0},
    [PROTO_CMD_PING] = {"PING", 0},
    [PROTO_CMD_VER] = {"VER", 0},
    [PROTO_CMD_INFO] = {"INFO", 0},
    [PROTO_CMD_DUTY] = {"DUTY", 2},
    [PROTO_CMD_OFF] = {"OFF", 0},
    [PROTO_CMD_STREAM] = {"STREAM", 1},
    [PROTO_CMD_STOP] = {"STOP", 0},
    [PROTO_CMD_WDT] = {"WDT", 1},
};
#define COMMAND_TABLE_SIZE (sizeof commands / sizeof commands[0])

static const char *const error_names[] = {
    [PROTO_OK] = "ok",
    [PROTO_ERR_OVERFLOW] = "overflow",
    [PROTO_ERR_TOO_LONG] = "too_long",
    [PROTO_ERR_FORMAT] = "format",
    [PROTO_ERR_CHECKSUM] = "checksum",
    [PROTO_ERR_UNKNOWN] = "unknown",
    [PROTO_ERR_ARITY] = "arity",
    [PROTO_ERR_NUMBER] = "number",
    [PROTO_ERR_RANGE] = "range",
    [PROTO_ERR_CHANNEL] = "channel",
};

const char *proto_cmd_name(proto_cmd_id id) {
    return (size_t)id < COMMAND_TABLE_SIZE ? commands[id].name : "?";
}

const char *proto_err_name(proto_err err) {
    return (size_t)err < sizeof error_names / sizeof error_names[0] ? error_names[err] : "?";
}

bool proto_checksum_passed(proto_err err) {
    return err == PROTO_OK || err > PROTO_ERR_CHECKSUM;
}

static bool is_upper_hex(char c) {
    return (c >= '0' && c <= '9') || (c >= 'A' && c <= 'F');
}

static uint8_t hex_value(char c) {
    return (uint8_t)(c <= '9' ? c - '0' : c - 'A' + 10);
}

/* Canonical decimal only ("0" or no leading zero), so every value has exactly one spelling on the wire. */
static bool parse_u32(const char *text, size_t len, uint32_t *out) {
    if (len == 0 || len > 10 || (len > 1 && text[0] == '0')) {
        return false;
    }
    uint32_t value = 0;
    for (size_t i = 0; i < len; i++) {
        char c = text[i];
        if (c < '0' || c > '9') {
            return false;
        }
        uint32_t digit = (uint32_t)(c - '0');
        if (value > (UINT32_MAX - digit) / 10u) {
            return false;
        }
        value = value * 10u + digit;
    }
    *out = value;
    return true;
}

static bool same_text(const char *a, size_t len, const char *name) {
    size_t i = 0;
    for (; i < len; i++) {
        if (name[i] == '\0' || name[i] != a[i]) {
            return false;
        }
    }
    return name[i] == '\0';
}

static proto_err check_range(proto_cmd *cmd, uint32_t value, uint32_t lo, uint32_t hi) {
    if (value < lo || value > hi) {
        cmd->range_lo = lo;
        cmd->range_hi = hi;
        return PROTO_ERR_RANGE;
    }
    return PROTO_OK;
}

proto_err proto_parse_command(const char *line, size_t len, proto_cmd *cmd) {
    cmd->id = PROTO_CMD_NONE;
    cmd->argc = 0;
    cmd->arg[0] = cmd->arg[1] = 0;
    cmd->range_lo = cmd->range_hi = 0;

    if (len + 1u > PROTO_MAX_COMMAND_LINE) {
        return PROTO_ERR_TOO_LONG;
    }
    for (size_t i = 0; i < len; i++) {
        if (line[i] < 0x20 || line[i] > 0x7E) {
            return PROTO_ERR_FORMAT;
        }
    }
    /* Exactly one '*', followed by exactly four upper-case hex digits. */
    if (len < 5 || line[len - 5] != '*') {
        return PROTO_ERR_FORMAT;
    }
    size_t body_len = len - 5;
    for (size_t i = 0; i < body_len; i++) {
        if (line[i] == '*') {
            return PROTO_ERR_FORMAT;
        }
    }
    uint16_t sent = 0;
    for (size_t i = body_len + 1; i < len; i++) {
        if (!is_upper_hex(line[i])) {
            return PROTO_ERR_FORMAT;
        }
        sent = (uint16_t)((sent << 4) | hex_value(line[i]));
    }
    if (proto_crc16(line, body_len) != sent) {
        return PROTO_ERR_CHECKSUM;
    }

    /* Split the body at commas: the name, then the arguments. */
    size_t name_len = 0;
    while (name_len < body_len && line[name_len] != ',') {
        name_len++;
    }
    for (size_t id = PROTO_CMD_NONE + 1; id < COMMAND_TABLE_SIZE && cmd->id == PROTO_CMD_NONE; id++) {
        if (same_text(line, name_len, commands[id].name)) {
            cmd->id = (proto_cmd_id)id;
        }
    }
    if (cmd->id == PROTO_CMD_NONE) {
        return PROTO_ERR_UNKNOWN;
    }

    /* Count the fields first so a wrong arity is reported as such even when a field is also malformed. */
    uint8_t fields = 0;
    for (size_t i = name_len; i < body_len; i++) {
        if (line[i] == ',') {
            fields++;
        }
    }
    if (fields != commands[cmd->id].argc) {
        return PROTO_ERR_ARITY;
    }
    size_t start = name_len + 1;
    for (uint8_t k = 0; k < fields; k++) {
        size_t end = start;
        while (end < body_len && line[end] != ',') {
            end++;
        }
        if (!parse_u32(line + start, end - start, &cmd->arg[k])) {
            return PROTO_ERR_NUMBER;
        }
        start = end + 1;
    }
    cmd->argc = fields;

    switch (cmd->id) {
    case PROTO_CMD_DUTY:
        return check_range(cmd, cmd->arg[1], 0, PROTO_DUTY_MAX);
    case PROTO_CMD_STREAM:
        return check_range(cmd, cmd->arg[0], PROTO_RATE_MIN, PROTO_RATE_MAX);
    case PROTO_CMD_WDT:
        return check_range(cmd, cmd->arg[0], PROTO_WATCHDOG_MIN_MS, PROTO_WATCHDOG_MAX_MS);
    default:
        return PROTO_OK;
    }
}

void proto_rx_init(proto_rx *rx) {
    rx->len = 0;
    rx->too_long = false;
    rx->lost = false;
}

bool proto_rx_feed(proto_rx *rx, uint8_t byte, bool lost, proto_cmd *cmd, proto_err *err) {
    if (lost) {
        rx->lost = true;
    }
    if (byte != '\n') {
        if (rx->len < sizeof rx->buf) {
            rx->buf[rx->len++] = (char)byte;
        } else {
            rx->too_long = true;
        }
        return false;
    }

    size_t len = rx->len;
    if (len > 0 && rx->buf[len - 1] == '\r') {
        len--;
    }
    bool was_lost = rx->lost;
    bool was_too_long = rx->too_long;
    proto_rx_init(rx);

    if (was_lost) {
        *err = PROTO_ERR_OVERFLOW;
    } else if (was_too_long) {
        *err = PROTO_ERR_TOO_LONG;
    } else if (len == 0) {
        /* A bare newline lets a host flush a half-sent line after reconnecting, so it earns no reply. */
        return false;
    } else {
        *err = proto_parse_command(rx->buf, len, cmd);
        return true;
    }
    cmd->id = PROTO_CMD_NONE;
    return true;
}

static void put_char(proto_line *line, char c) {
    if (line->len < line->cap) {
        line->buf[line->len++] = c;
    } else {
        line->overflow = true;
    }
}

static void put_text(proto_line *line, const char *text) {
    while (*text != '\0') {
        put_char(line, *text++);
    }
}

/*
 * Digits by repeated subtraction of powers of ten, not by % and /: the AVR has no divider, and a 32-bit
 * software division costs ~600 cycles, so a 6-digit value would take ~7000 cycles and a 32-channel frame
 * ~14 ms. This way a value costs at most 81 compare-and-subtract steps.
 */
static void put_u32(proto_line *line, uint32_t value) {
    static const uint32_t powers[] = {
        1000000000UL, 100000000UL, 10000000UL, 1000000UL, 100000UL, 10000UL, 1000UL, 100UL, 10UL,
    };
    bool leading = true;
    for (size_t i = 0; i < sizeof powers / sizeof powers[0]; i++) {
        char digit = '0';
        while (value >= powers[i]) {
            value -= powers[i];
            digit++;
        }
        if (digit != '0' || !leading) {
            put_char(line, digit);
            leading = false;
        }
    }
    put_char(line, (char)('0' + value));
}

void proto_line_begin(proto_line *line, char *buf, size_t cap, const char *tag) {
    line->buf = buf;
    line->cap = cap;
    line->len = 0;
    line->overflow = false;
    put_text(line, tag);
}

void proto_line_str(proto_line *line, const char *field) {
    put_char(line, ',');
    put_text(line, field);
}

void proto_line_u32(proto_line *line, uint32_t value) {
    put_char(line, ',');
    put_u32(line, value);
}

void proto_line_value(proto_line *line, uint32_t value) {
    if (value == PROTO_VALUE_UNDER) {
        proto_line_str(line, "LO");
    } else if (value == PROTO_VALUE_OVER) {
        proto_line_str(line, "HI");
    } else {
        proto_line_u32(line, value);
    }
}

size_t proto_line_end(proto_line *line) {
    static const char hex[] = "0123456789ABCDEF";
    uint16_t crc = proto_crc16(line->buf, line->overflow ? 0 : line->len);
    put_char(line, '*');
    for (int shift = 12; shift >= 0; shift -= 4) {
        put_char(line, hex[(crc >> shift) & 0xFu]);
    }
    put_char(line, '\n');
    return line->overflow ? 0 : line->len;
}

size_t proto_format_frame(char *buf, size_t cap, uint16_t seq, uint32_t t_us, const uint32_t *values,
                          uint8_t count) {
    proto_line line;
    proto_line_begin(&line, buf, cap, "D");
    proto_line_u32(&line, seq);
    proto_line_u32(&line, t_us);
    for (uint8_t i = 0; i < count; i++) {
        proto_line_value(&line, values[i]);
    }
    return proto_line_end(&line);
}

size_t proto_format_error(char *buf, size_t cap, const proto_cmd *cmd, proto_err err) {
    proto_line line;
    proto_line_begin(&line, buf, cap, "ERR");
    proto_line_str(&line, proto_cmd_name(cmd->id));
    proto_line_str(&line, proto_err_name(err));
    if (err == PROTO_ERR_RANGE || err == PROTO_ERR_CHANNEL) {
        proto_line_u32(&line, cmd->range_lo);
        put_char(&line, '-');
        put_u32(&line, cmd->range_hi);
    }
    return proto_line_end(&line);
}

size_t proto_frame_max_len(uint8_t count, uint32_t max_value) {
    size_t digits = 1;
    for (uint32_t v = max_value; v >= 10u; v /= 10u) {
        digits++;
    }
    if (digits < 2) {
        digits = 2; /* "LO" and "HI" */
    }
    /* "D," + seq (5) + "," + t_us (10) + count * ("," + value) + "*XXXX\n" */
    return 2u + 5u + 1u + 10u + (size_t)count * (1u + digits) + 6u;
}
