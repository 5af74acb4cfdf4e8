/* The XCP slave of the mbd POSIX target (see rt_xcp.h).
 *
 * Reference: ASAM MCD-1 XCP 1.x, part 2 "Protocol Layer Specification" (command and
 * response packets, error codes, dynamic DAQ configuration) and the "XCP on CAN"
 * transport layer (one packet per frame, identifiers from the A2L). */
#include "rt_xcp.h"

#include <math.h>
#include <string.h>

/* command codes (protocol layer, section "commands") */
enum {
    CMD_CONNECT = 0xFF,
    CMD_DISCONNECT = 0xFE,
    CMD_GET_STATUS = 0xFD,
    CMD_SYNCH = 0xFC,
    CMD_GET_COMM_MODE_INFO = 0xFB,
    CMD_GET_ID = 0xFA,
    CMD_SET_MTA = 0xF6,
    CMD_UPLOAD = 0xF5,
    CMD_SHORT_UPLOAD = 0xF4,
    CMD_DOWNLOAD = 0xF0,
    CMD_SHORT_DOWNLOAD = 0xED,
    CMD_SET_DAQ_PTR = 0xE2,
    CMD_WRITE_DAQ = 0xE1,
    CMD_SET_DAQ_LIST_MODE = 0xE0,
    CMD_START_STOP_DAQ_LIST = 0xDE,
    CMD_START_STOP_SYNCH = 0xDD,
    CMD_GET_DAQ_CLOCK = 0xDC,
    CMD_GET_DAQ_PROCESSOR_INFO = 0xDA,
    CMD_GET_DAQ_RESOLUTION_INFO = 0xD9,
    CMD_GET_DAQ_EVENT_INFO = 0xD7,
    CMD_FREE_DAQ = 0xD6,
    CMD_ALLOC_DAQ = 0xD5,
    CMD_ALLOC_ODT = 0xD4,
    CMD_ALLOC_ODT_ENTRY = 0xD3
};

/* error codes */
enum {
    ERR_CMD_SYNCH = 0x00,
    ERR_DAQ_ACTIVE = 0x11,
    ERR_CMD_UNKNOWN = 0x20,
    ERR_CMD_SYNTAX = 0x21,
    ERR_OUT_OF_RANGE = 0x22,
    ERR_ACCESS_DENIED = 0x24,
    ERR_MODE_NOT_VALID = 0x27,
    ERR_SEQUENCE = 0x29,
    ERR_DAQ_CONFIG = 0x2A,
    ERR_MEMORY_OVERFLOW = 0x30
};

#define PID_RES 0xFF
#define PID_ERR 0xFE
#define RESOURCE_CAL_PAG 0x01
#define RESOURCE_DAQ 0x04
#define COMM_MODE_OPTIONAL 0x80 /* GET_COMM_MODE_INFO answers */
#define SESSION_DAQ_RUNNING 0x40
#define DAQ_MODE_TIMESTAMP 0x10
#define DAQ_MODE_PID_OFF 0x20
#define DAQ_MODE_DIRECTION_STIM 0x02
#define TIMESTAMP_BYTES 4 /* DWORD, unit 1 us (the A2L's TIMESTAMP_SUPPORTED) */
#define TIMESTAMP_MODE (0x04 | 0x08 | (0x3 << 4)) /* SIZE_DWORD, fixed, UNIT_1US */

uint32_t rt_xcp_address(const void *p) { return (uint32_t)((uintptr_t)p & 0xFFFFFFFFu); }

/* little-endian fields: the target's byte order (the A2L says BYTE_ORDER_MSB_LAST) */
static unsigned get16(const uint8_t *b) { return (unsigned)b[0] | ((unsigned)b[1] << 8); }

static uint32_t get32(const uint8_t *b)
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) |
           ((uint32_t)b[3] << 24);
}

static void put16(uint8_t *b, unsigned v)
{
    b[0] = (uint8_t)(v & 0xFFu);
    b[1] = (uint8_t)((v >> 8) & 0xFFu);
}

static void put32(uint8_t *b, uint32_t v)
{
    int i;
    for (i = 0; i < 4; i++)
        b[i] = (uint8_t)((v >> (8 * i)) & 0xFFu);
}

static uint32_t timestamp_us(long long t_ns)
{
    return (uint32_t)((unsigned long long)(t_ns < 0 ? 0 : t_ns) / 1000ull);
}

void rt_xcp_init(rt_xcp_t *x, const rt_xcp_desc_t *desc, int can_fd, rt_xcp_send_fn send,
                 void *ctx)
{
    memset(x, 0, sizeof *x);
    x->desc = desc;
    x->send = send;
    x->ctx = ctx;
    x->can_fd = can_fd && desc != NULL && desc->can_fd;
    x->max_cto = x->max_dto = x->can_fd ? RT_XCP_MAX_CTO_FD : RT_XCP_MAX_CTO_CLASSIC;
    x->pending_region = -1;
}

int rt_xcp_owns(const rt_xcp_t *x, const rt_frame_t *f)
{
    if (x->desc == NULL || (f->flags & (RT_FRAME_EXTENDED | RT_FRAME_REMOTE | RT_FRAME_ERROR)))
        return 0;
    if (f->id == x->desc->cmd_id)
        return 1;
    return f->id == x->desc->res_id ? 2 : 0;
}

/* ------------------------------------------------------------------ packets */

/* The smallest frame length >= len the bus carries (CAN FD lengths above 8). */
static unsigned frame_length(unsigned len)
{
    static const unsigned fd[] = {12, 16, 20, 24, 32, 48, 64};
    unsigned i;
    if (len <= 8)
        return len;
    for (i = 0; i < sizeof fd / sizeof *fd; i++)
        if (len <= fd[i])
            return fd[i];
    return 64;
}

static int send_packet(rt_xcp_t *x, const uint8_t *data, unsigned len)
{
    rt_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = x->desc->res_id;
    f.flags = x->can_fd ? RT_FRAME_FD : 0;
    f.len = (uint8_t)frame_length(len); /* the padding stays 0 */
    memcpy(f.data, data, len);
    return x->send(x->ctx, &f);
}

static void respond(rt_xcp_t *x, const uint8_t *data, unsigned len)
{
    (void)send_packet(x, data, len);
}

static void ok(rt_xcp_t *x)
{
    uint8_t r = PID_RES;
    respond(x, &r, 1);
}

static void send_error(rt_xcp_t *x, uint8_t code)
{
    uint8_t r[2];
    r[0] = PID_ERR;
    r[1] = code;
    x->counters.errors++;
    respond(x, r, 2);
}

/* ------------------------------------------------------------------ memory */

/* The region holding the byte at addr (*offset: its place in it), or -1. */
static int region_of(const rt_xcp_t *x, uint32_t addr, unsigned *offset)
{
    int i;
    for (i = 0; i < x->desc->n_regions; i++) {
        const rt_xcp_region_t *r = &x->desc->regions[i];
        uint32_t off = addr - rt_xcp_address(r->ptr); /* wraps: below is huge */
        if (off < r->size) {
            *offset = (unsigned)off;
            return i;
        }
    }
    return -1;
}

/* The read-only text (the GET_ID text, an event's name) holding the byte at addr, or
 * NULL; *avail: its bytes from addr on. */
static const unsigned char *text_at(const rt_xcp_t *x, uint32_t addr, unsigned *avail)
{
    int i;
    for (i = -1; i < x->desc->n_events; i++) {
        const char *t = i < 0 ? x->desc->id : x->desc->events[i].name;
        uint32_t off = addr - rt_xcp_address(t);
        size_t n = strlen(t);
        if (off < n) {
            *avail = (unsigned)(n - off);
            return (const unsigned char *)t + off;
        }
    }
    return NULL;
}

/* Copy n bytes at addr into out when every one lies in a described region or text: 0,
 * or -1. */
static int read_memory(const rt_xcp_t *x, uint32_t addr, unsigned n, uint8_t *out)
{
    while (n > 0) {
        unsigned off, take;
        const unsigned char *from;
        int i = region_of(x, addr, &off);
        if (i >= 0) {
            take = x->desc->regions[i].size - off;
            from = x->desc->regions[i].ptr + off;
        } else if ((from = text_at(x, addr, &take)) == NULL) {
            return -1;
        }
        if (take > n)
            take = n;
        memcpy(out, from, take);
        out += take;
        addr += take;
        n -= take;
    }
    return 0;
}

/* Write n bytes at addr: every byte must belong to a CHARACTERISTIC (else
 * ERR_ACCESS_DENIED).  A value whose 8 bytes are all given (now, or with the bytes of the
 * piece written before) is applied when finite and inside its limits; if any is not,
 * none is (ERR_OUT_OF_RANGE).  A value left incomplete waits for its other bytes (the
 * one pending value; a write to another value drops it).  Returns 0 or an error code. */
static int write_memory(rt_xcp_t *x, uint32_t addr, unsigned n, const uint8_t *data)
{
    /* at most MAX_CTO (64) bytes: 9 float64 values touched */
    int touched[RT_XCP_MAX_CTO_FD / 8 + 2];
    unsigned char value[RT_XCP_MAX_CTO_FD / 8 + 2][8];
    unsigned mask[RT_XCP_MAX_CTO_FD / 8 + 2];
    int n_touched = 0, k;
    uint32_t a = addr;
    unsigned left = n;
    const uint8_t *d = data;
    while (left > 0) {
        unsigned off, take;
        int i = region_of(x, a, &off);
        const rt_xcp_region_t *r;
        if (i < 0 || x->desc->regions[i].param < 0 || x->desc->regions[i].size != 8)
            return ERR_ACCESS_DENIED;
        if (n_touched == (int)(sizeof touched / sizeof *touched))
            return ERR_OUT_OF_RANGE; /* more than a command can carry: not reached */
        r = &x->desc->regions[i];
        take = r->size - off;
        if (take > left)
            take = left;
        touched[n_touched] = i;
        if (x->pending_region == i) {
            memcpy(value[n_touched], x->pending, 8);
            mask[n_touched] = x->pending_mask;
        } else {
            memcpy(value[n_touched], r->ptr, 8);
            mask[n_touched] = 0;
        }
        memcpy(value[n_touched] + off, d, take);
        mask[n_touched] |= ((1u << take) - 1u) << off;
        n_touched++;
        a += take;
        d += take;
        left -= take;
    }
    for (k = 0; k < n_touched; k++) {
        const rt_xcp_region_t *r = &x->desc->regions[touched[k]];
        double v;
        if (mask[k] != 0xFFu)
            continue;
        memcpy(&v, value[k], sizeof v);
        if (!isfinite(v) || v < r->lo || v > r->hi) {
            if (x->pending_region == touched[k])
                x->pending_region = -1;
            return ERR_OUT_OF_RANGE;
        }
    }
    for (k = 0; k < n_touched; k++) {
        const rt_xcp_region_t *r = &x->desc->regions[touched[k]];
        double v;
        if (mask[k] != 0xFFu) { /* the first or last piece of a value: it waits */
            x->pending_region = touched[k];
            memcpy(x->pending, value[k], 8);
            x->pending_mask = mask[k];
            continue;
        }
        if (x->pending_region == touched[k])
            x->pending_region = -1;
        memcpy(&v, value[k], sizeof v);
        if (x->desc->set_param(r->param, v) != 0)
            return ERR_OUT_OF_RANGE; /* checked above: the controller agrees */
        x->counters.writes++;
    }
    return 0;
}

static void upload(rt_xcp_t *x, uint32_t addr, unsigned n)
{
    uint8_t r[RT_XCP_MAX_CTO_FD];
    if (n == 0 || n > x->max_cto - 1) {
        send_error(x, ERR_OUT_OF_RANGE); /* no slave block mode: one response frame */
        return;
    }
    if (read_memory(x, addr, n, r + 1) != 0) {
        send_error(x, ERR_ACCESS_DENIED);
        return;
    }
    r[0] = PID_RES;
    x->mta = addr + n;
    respond(x, r, n + 1);
}

static void download(rt_xcp_t *x, uint32_t addr, unsigned n, const uint8_t *data)
{
    int rc = write_memory(x, addr, n, data);
    if (rc != 0) {
        send_error(x, (uint8_t)rc);
        return;
    }
    x->mta = addr + n;
    ok(x);
}

/* ------------------------------------------------------------------ DAQ */

static void free_daq(rt_xcp_t *x)
{
    x->n_daq = x->n_odt = x->n_entries = x->n_segments = 0;
    x->daq_state = 0;
    x->ptr_set = 0;
    x->daq_running = 0;
}

static int any_running(const rt_xcp_t *x)
{
    unsigned i;
    for (i = 0; i < x->n_daq; i++)
        if (x->daq[i].running)
            return 1;
    return 0;
}

/* Resolve the entry at the DAQ pointer to contiguous pieces of described memory. */
static int write_daq(rt_xcp_t *x, unsigned size, uint32_t addr)
{
    const rt_xcp_odt_t *odt;
    rt_xcp_entry_t *e;
    unsigned first = x->n_segments, used = 0, payload = 0, i;
    uint32_t a = addr;
    unsigned left = size;
    if (!x->ptr_set)
        return ERR_SEQUENCE;
    odt = &x->odt[x->daq[x->ptr_daq].first_odt + x->ptr_odt];
    if (x->ptr_entry >= odt->n_entries)
        return ERR_OUT_OF_RANGE; /* past the ODT's last entry */
    if (size == 0 || size > x->max_dto - 1)
        return ERR_OUT_OF_RANGE;
    for (i = 0; i < odt->n_entries; i++)
        if (i != x->ptr_entry)
            payload += x->entry[odt->first_entry + i].size;
    if (payload + size > x->max_dto - 1)
        return ERR_DAQ_CONFIG; /* the ODT would not fit one DTO */
    while (left > 0) {
        unsigned off, take;
        int r = region_of(x, a, &off);
        if (r < 0)
            return ERR_ACCESS_DENIED;
        if (first + used >= RT_XCP_MAX_SEGMENTS)
            return ERR_MEMORY_OVERFLOW;
        take = x->desc->regions[r].size - off;
        if (take > left)
            take = left;
        x->segment[first + used].ptr = x->desc->regions[r].ptr + off;
        x->segment[first + used].size = take;
        used++;
        a += take;
        left -= take;
    }
    e = &x->entry[odt->first_entry + x->ptr_entry];
    e->addr = addr;
    e->size = size;
    e->first_segment = first;
    e->n_segments = used;
    x->n_segments = first + used; /* a rewritten entry leaves its old pieces unused */
    x->ptr_entry++;
    return 0;
}

/* Largest first-ODT payload of a list in its mode. */
static int daq_list_fits(const rt_xcp_t *x, const rt_xcp_daq_t *d)
{
    unsigned o;
    for (o = 0; o < d->n_odts; o++) {
        const rt_xcp_odt_t *odt = &x->odt[d->first_odt + o];
        unsigned i, bytes = 1 + ((o == 0 && (d->mode & DAQ_MODE_TIMESTAMP)) ? TIMESTAMP_BYTES : 0);
        for (i = 0; i < odt->n_entries; i++)
            bytes += x->entry[odt->first_entry + i].size;
        if (bytes > x->max_dto)
            return 0;
    }
    return 1;
}

static void start_stop_list(rt_xcp_t *x, rt_xcp_daq_t *d, int start)
{
    d->running = (uint8_t)(start != 0);
    d->countdown = 0;
    d->selected = 0;
    x->daq_running = any_running(x);
}

static void send_daq_list(rt_xcp_t *x, const rt_xcp_daq_t *d, long long t_ns)
{
    unsigned o;
    for (o = 0; o < d->n_odts; o++) {
        uint8_t p[RT_XCP_MAX_CTO_FD];
        unsigned at = 1, i;
        const rt_xcp_odt_t *odt = &x->odt[d->first_odt + o];
        p[0] = (uint8_t)(d->first_odt + o); /* absolute ODT number */
        if (o == 0 && (d->mode & DAQ_MODE_TIMESTAMP)) {
            put32(p + 1, timestamp_us(t_ns));
            at += TIMESTAMP_BYTES;
        }
        for (i = 0; i < odt->n_entries; i++) {
            const rt_xcp_entry_t *e = &x->entry[odt->first_entry + i];
            unsigned s;
            for (s = 0; s < e->n_segments; s++) {
                const rt_xcp_segment_t *g = &x->segment[e->first_segment + s];
                memcpy(p + at, g->ptr, g->size); /* fits: checked at START */
                at += g->size;
            }
        }
        if (send_packet(x, p, at) == 0)
            x->counters.dtos++;
        else
            x->counters.dto_lost++;
    }
}

void rt_xcp_event(rt_xcp_t *x, unsigned event, long long t_ns)
{
    unsigned i;
    if (!x->daq_running)
        return;
    for (i = 0; i < x->n_daq; i++) {
        rt_xcp_daq_t *d = &x->daq[i];
        if (!d->running || d->event != event)
            continue;
        if (d->countdown > 0) {
            d->countdown--;
            continue;
        }
        d->countdown = (uint8_t)(d->prescaler - 1u);
        d->samples++;
        send_daq_list(x, d, t_ns);
    }
}

/* ------------------------------------------------------------------ commands */

static void do_connect(rt_xcp_t *x)
{
    uint8_t r[8];
    x->connected = 1;
    x->pending_region = -1;
    r[0] = PID_RES;
    r[1] = RESOURCE_CAL_PAG | RESOURCE_DAQ;
    r[2] = COMM_MODE_OPTIONAL; /* Intel byte order, byte granularity, no block mode */
    r[3] = (uint8_t)x->max_cto;
    put16(r + 4, x->max_dto);
    r[6] = 1; /* protocol layer version 1.x */
    r[7] = 1; /* transport layer version 1.x */
    respond(x, r, 8);
}

static void do_disconnect(rt_xcp_t *x)
{
    unsigned i;
    for (i = 0; i < x->n_daq; i++)
        x->daq[i].running = x->daq[i].selected = 0;
    x->daq_running = 0;
    ok(x);
    x->connected = 0;
    x->pending_region = -1;
}

static void get_id(rt_xcp_t *x, uint8_t type)
{
    uint8_t r[8];
    size_t len = 0;
    const char *id = x->desc->id;
    if (type == 0 || type == 1) /* ASCII text; ASAM-MC2 file name without extension */
        len = strlen(id);
    memset(r, 0, sizeof r);
    r[0] = PID_RES;
    r[1] = 0; /* mode 0: the text is read with UPLOAD from the MTA */
    put32(r + 4, (uint32_t)len);
    if (len > 0)
        x->mta = rt_xcp_address(id);
    respond(x, r, 8);
}

static void get_daq_event_info(rt_xcp_t *x, unsigned event)
{
    uint8_t r[7];
    const rt_xcp_event_t *e;
    double cycle = 0.0;
    unsigned unit;
    if ((int)event >= x->desc->n_events) {
        send_error(x, ERR_OUT_OF_RANGE);
        return;
    }
    e = &x->desc->events[event];
    /* the period as a whole number (<= 255) of the coarsest unit that gives one, as in
     * the A2L's EVENT; 0: not periodic in these units */
    for (unit = 10; unit-- > 0;) {
        cycle = e->period / pow(10.0, (double)unit - 9.0);
        if (cycle <= 255.0 && fabs(cycle - floor(cycle + 0.5)) <= 1e-9 * cycle)
            break;
    }
    if (unit > 9u) {
        cycle = 0.0;
        unit = 9;
    }
    cycle = floor(cycle + 0.5);
    if (cycle < 1.0)
        cycle = 0.0;
    r[0] = PID_RES;
    r[1] = 0x04; /* DAQ */
    r[2] = 0xFF; /* any number of DAQ lists */
    r[3] = (uint8_t)strlen(e->name);
    r[4] = (uint8_t)cycle; /* 0: not periodic in these units */
    r[5] = (uint8_t)unit;
    r[6] = 0; /* priority */
    x->mta = rt_xcp_address(e->name);
    respond(x, r, 7);
}

static void daq_command(rt_xcp_t *x, const uint8_t *c, unsigned len, long long t_ns)
{
    uint8_t r[8];
    unsigned k;
    int rc;
    memset(r, 0, sizeof r);
    r[0] = PID_RES;
    switch (c[0]) {
    case CMD_GET_DAQ_PROCESSOR_INFO:
        r[1] = 0x01 | 0x02 | 0x10; /* dynamic, prescaler, timestamps; no overload bits */
        put16(r + 2, RT_XCP_MAX_DAQ);
        put16(r + 4, (unsigned)x->desc->n_events);
        r[6] = 0;    /* no predefined lists */
        r[7] = 0x00; /* optimisation default, address extension free, absolute PID */
        respond(x, r, 8);
        return;
    case CMD_GET_DAQ_RESOLUTION_INFO:
        r[1] = 1;                        /* ODT entry granularity: bytes */
        r[2] = (uint8_t)(x->max_dto - 1); /* largest ODT entry */
        r[3] = 1;
        r[4] = 0; /* no STIM */
        r[5] = TIMESTAMP_MODE;
        put16(r + 6, 1); /* one tick = 1 us */
        respond(x, r, 8);
        return;
    case CMD_GET_DAQ_CLOCK:
        put32(r + 4, timestamp_us(t_ns));
        respond(x, r, 8);
        return;
    case CMD_GET_DAQ_EVENT_INFO:
        if (len < 4)
            break;
        get_daq_event_info(x, get16(c + 2));
        return;
    case CMD_FREE_DAQ:
        if (x->daq_running) {
            send_error(x, ERR_DAQ_ACTIVE);
            return;
        }
        free_daq(x);
        ok(x);
        return;
    case CMD_ALLOC_DAQ:
        if (len < 4)
            break;
        k = get16(c + 2);
        if (x->daq_state != 0) {
            send_error(x, ERR_SEQUENCE);
        } else if (k > RT_XCP_MAX_DAQ) {
            send_error(x, ERR_MEMORY_OVERFLOW);
        } else {
            memset(x->daq, 0, sizeof x->daq);
            x->n_daq = k;
            x->daq_state = 1;
            ok(x);
        }
        return;
    case CMD_ALLOC_ODT:
        if (len < 5)
            break;
        k = get16(c + 2);
        if (x->daq_state != 1 && x->daq_state != 2) {
            send_error(x, ERR_SEQUENCE);
        } else if (k >= x->n_daq || x->daq[k].n_odts != 0) {
            send_error(x, ERR_OUT_OF_RANGE);
        } else if (x->n_odt + c[4] > RT_XCP_MAX_ODT) {
            send_error(x, ERR_MEMORY_OVERFLOW);
        } else {
            x->daq[k].first_odt = x->n_odt;
            x->daq[k].n_odts = c[4];
            memset(&x->odt[x->n_odt], 0, sizeof(rt_xcp_odt_t) * c[4]);
            x->n_odt += c[4];
            x->daq_state = 2;
            ok(x);
        }
        return;
    case CMD_ALLOC_ODT_ENTRY:
        if (len < 6)
            break;
        k = get16(c + 2);
        if (x->daq_state != 2 && x->daq_state != 3) {
            send_error(x, ERR_SEQUENCE);
        } else if (k >= x->n_daq || c[4] >= x->daq[k].n_odts ||
                   x->odt[x->daq[k].first_odt + c[4]].n_entries != 0) {
            send_error(x, ERR_OUT_OF_RANGE);
        } else if (x->n_entries + c[5] > RT_XCP_MAX_ENTRIES) {
            send_error(x, ERR_MEMORY_OVERFLOW);
        } else {
            rt_xcp_odt_t *odt = &x->odt[x->daq[k].first_odt + c[4]];
            odt->first_entry = x->n_entries;
            odt->n_entries = c[5];
            memset(&x->entry[x->n_entries], 0, sizeof(rt_xcp_entry_t) * c[5]);
            x->n_entries += c[5];
            x->daq_state = 3;
            ok(x);
        }
        return;
    case CMD_SET_DAQ_PTR:
        if (len < 6)
            break;
        k = get16(c + 2);
        if (k >= x->n_daq || c[4] >= x->daq[k].n_odts ||
            c[5] >= x->odt[x->daq[k].first_odt + c[4]].n_entries) {
            send_error(x, ERR_OUT_OF_RANGE);
        } else if (x->daq[k].running) {
            send_error(x, ERR_DAQ_ACTIVE);
        } else {
            x->ptr_set = 1;
            x->ptr_daq = k;
            x->ptr_odt = c[4];
            x->ptr_entry = c[5];
            ok(x);
        }
        return;
    case CMD_WRITE_DAQ:
        if (len < 8)
            break;
        if (c[1] != 0xFF || c[3] != 0) { /* bit offsets (bit STIM) and address extensions */
            send_error(x, ERR_OUT_OF_RANGE);
            return;
        }
        if (x->ptr_set && x->daq[x->ptr_daq].running) {
            send_error(x, ERR_DAQ_ACTIVE);
            return;
        }
        rc = write_daq(x, c[2], get32(c + 4));
        if (rc != 0)
            send_error(x, (uint8_t)rc);
        else
            ok(x);
        return;
    case CMD_SET_DAQ_LIST_MODE:
        if (len < 8)
            break;
        k = get16(c + 2);
        if (k >= x->n_daq) {
            send_error(x, ERR_OUT_OF_RANGE);
        } else if ((c[1] & (DAQ_MODE_DIRECTION_STIM | DAQ_MODE_PID_OFF)) ||
                   (c[1] & ~(DAQ_MODE_TIMESTAMP | DAQ_MODE_DIRECTION_STIM | DAQ_MODE_PID_OFF))) {
            send_error(x, ERR_MODE_NOT_VALID); /* DAQ with or without timestamps only */
        } else if ((int)get16(c + 4) >= x->desc->n_events || c[6] == 0) {
            send_error(x, ERR_OUT_OF_RANGE);
        } else if (x->daq[k].running) {
            send_error(x, ERR_DAQ_ACTIVE);
        } else {
            x->daq[k].mode = c[1];
            x->daq[k].event = (uint16_t)get16(c + 4);
            x->daq[k].prescaler = c[6];
            ok(x);
        }
        return;
    case CMD_START_STOP_DAQ_LIST:
        if (len < 4)
            break;
        k = get16(c + 2);
        if (k >= x->n_daq || c[1] > 2) {
            send_error(x, ERR_OUT_OF_RANGE);
        } else if (c[1] != 0 && (x->daq[k].n_odts == 0 || x->daq[k].prescaler == 0)) {
            send_error(x, ERR_DAQ_CONFIG); /* not configured (SET_DAQ_LIST_MODE) */
        } else if (c[1] != 0 && !daq_list_fits(x, &x->daq[k])) {
            send_error(x, ERR_DAQ_CONFIG); /* first ODT and the timestamp exceed MAX_DTO */
        } else {
            if (c[1] == 2)
                x->daq[k].selected = 1;
            else
                start_stop_list(x, &x->daq[k], c[1]);
            r[1] = (uint8_t)x->daq[k].first_odt; /* FIRST_PID */
            respond(x, r, 2);
        }
        return;
    case CMD_START_STOP_SYNCH:
        if (len < 2)
            break;
        if (c[1] > 2) {
            send_error(x, ERR_MODE_NOT_VALID);
            return;
        }
        for (k = 0; k < x->n_daq; k++) {
            rt_xcp_daq_t *d = &x->daq[k];
            if (c[1] == 0)
                start_stop_list(x, d, 0); /* stop all */
            else if (d->selected)
                start_stop_list(x, d, c[1] == 1);
        }
        ok(x);
        return;
    default:
        send_error(x, ERR_CMD_UNKNOWN);
        return;
    }
    send_error(x, ERR_CMD_SYNTAX); /* shorter than the command */
}

void rt_xcp_command(rt_xcp_t *x, const rt_frame_t *f, long long t_ns)
{
    const uint8_t *c = f->data;
    unsigned len = f->len;
    uint8_t r[8];
    if (len > RT_FRAME_MAX)
        len = RT_FRAME_MAX;
    if (len == 0 || (!x->connected && c[0] != CMD_CONNECT)) {
        x->counters.ignored++; /* a disconnected slave answers CONNECT only */
        return;
    }
    x->counters.commands++;
    switch (c[0]) {
    case CMD_CONNECT:
        if (len < 2) {
            send_error(x, ERR_CMD_SYNTAX);
            return;
        }
        do_connect(x);
        return;
    case CMD_DISCONNECT:
        do_disconnect(x);
        return;
    case CMD_GET_STATUS:
        memset(r, 0, sizeof r);
        r[0] = PID_RES;
        r[1] = x->daq_running ? SESSION_DAQ_RUNNING : 0;
        r[2] = 0; /* no resource is protected (no seed and key) */
        respond(x, r, 6);
        return;
    case CMD_SYNCH:
        send_error(x, ERR_CMD_SYNCH); /* the answer SYNCH expects */
        return;
    case CMD_GET_COMM_MODE_INFO:
        memset(r, 0, sizeof r);
        r[0] = PID_RES;
        r[2] = 0; /* no master block mode, no interleaved mode */
        r[4] = 0; /* MAX_BS */
        r[5] = 0; /* MIN_ST */
        r[6] = 0; /* QUEUE_SIZE */
        r[7] = 0x10; /* driver version 1.0 */
        respond(x, r, 8);
        return;
    case CMD_GET_ID:
        if (len < 2)
            break;
        get_id(x, c[1]);
        return;
    case CMD_SET_MTA:
        if (len < 8)
            break;
        if (c[3] != 0) {
            send_error(x, ERR_OUT_OF_RANGE); /* one address space: extension 0 */
            return;
        }
        x->mta = get32(c + 4);
        ok(x);
        return;
    case CMD_UPLOAD:
        if (len < 2)
            break;
        upload(x, x->mta, c[1]);
        return;
    case CMD_SHORT_UPLOAD:
        if (len < 8)
            break;
        if (c[3] != 0) {
            send_error(x, ERR_OUT_OF_RANGE);
            return;
        }
        upload(x, get32(c + 4), c[1]);
        return;
    case CMD_DOWNLOAD:
        if (len < 2)
            break;
        if (c[1] == 0 || c[1] > x->max_cto - 2) {
            send_error(x, ERR_OUT_OF_RANGE);
            return;
        }
        if (len < 2u + c[1])
            break;
        download(x, x->mta, c[1], c + 2);
        return;
    case CMD_SHORT_DOWNLOAD:
        if (len < 8)
            break;
        if (c[1] == 0 || c[1] > x->max_cto - 8 || c[3] != 0) {
            send_error(x, ERR_OUT_OF_RANGE);
            return;
        }
        download(x, get32(c + 4), c[1], c + 8);
        return;
    default:
        daq_command(x, c, len, t_ns);
        return;
    }
    send_error(x, ERR_CMD_SYNTAX);
}
