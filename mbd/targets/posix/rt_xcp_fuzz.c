/* libFuzzer entry point: the XCP slave's command decoder of one model (rt_xcp.c).
 *
 * An input is one byte of options (bit 0: the bus is CAN FD, so MAX_CTO is 64, else 8),
 * then a sequence of records (length, mode, length bytes), each one command frame from
 * the master (cut to the frame size of the bus).  Mode bit 0 points the frame's address
 * field (bytes 4..7, as SET_MTA, SHORT_UPLOAD, SHORT_DOWNLOAD and WRITE_DAQ carry it) at
 * a described region (byte 4 picks which, byte 5 the offset from 4 bytes before it to 11
 * after), so that the fuzzer reaches real memory without knowing this executable's
 * addresses.  After every record the controller steps and the DAQ event runs.
 *
 * Whatever arrives: every packet the slave sends fits the bus (MAX_CTO / MAX_DTO) and is
 * a response (0xFF), an error (0xFE, with a code of the standard) or a DAQ packet (an ODT
 * number below 0xFC); every tunable parameter stays finite and inside its A2L limits; and
 * AddressSanitizer sees no access out of bounds (else abort()). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "rt_model.h"
#include "rt_xcp.h"

#define MAX_IO 256

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static unsigned max_packet;

static int is_standard_error(uint8_t code)
{
    static const uint8_t codes[] = {0x00, 0x10, 0x11, 0x12, 0x20, 0x21, 0x22, 0x23, 0x24,
                                    0x25, 0x26, 0x27, 0x28, 0x29, 0x2A, 0x2B, 0x30, 0x31,
                                    0x32};
    size_t i;
    for (i = 0; i < sizeof codes; i++)
        if (codes[i] == code)
            return 1;
    return 0;
}

static int check_packet(void *ctx, const rt_frame_t *f)
{
    (void)ctx;
    if (f->len == 0 || f->len > max_packet || f->id != rt_model.xcp->res_id) {
        fprintf(stderr, "rt_xcp_fuzz: a packet of %u bytes on 0x%lx (MAX_CTO %u)\n",
                (unsigned)f->len, (unsigned long)f->id, max_packet);
        abort();
    }
    if (f->data[0] == 0xFE && (f->len < 2 || !is_standard_error(f->data[1]))) {
        fprintf(stderr, "rt_xcp_fuzz: error packet with code 0x%02x\n", f->data[1]);
        abort();
    }
    if (f->data[0] != 0xFF && f->data[0] != 0xFE && f->data[0] >= 0xFC) {
        fprintf(stderr, "rt_xcp_fuzz: packet identifier 0x%02x\n", f->data[0]);
        abort();
    }
    return 0;
}

static void check_params(size_t record)
{
    const rt_xcp_desc_t *d = rt_model.xcp;
    int i;
    for (i = 0; i < d->n_regions; i++) {
        const rt_xcp_region_t *r = &d->regions[i];
        double v;
        if (r->param < 0)
            continue;
        if (rt_model.get_param(r->param, &v) != 0 || !isfinite(v) || v < r->lo || v > r->hi) {
            fprintf(stderr, "rt_xcp_fuzz: parameter %s is %g outside [%g, %g] after record %lu\n",
                    rt_model.param_names[r->param], v, r->lo, r->hi, (unsigned long)record);
            abort();
        }
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static rt_xcp_t xcp;
    static double u[MAX_IO], y[MAX_IO];
    const rt_model_t *m = &rt_model;
    const rt_xcp_desc_t *d = m->xcp;
    size_t at = 1, record = 0;
    long long t_ns = 0;
    int i, fd;
    if (size < 1 || m->n_inputs > MAX_IO || m->n_outputs > MAX_IO || d == NULL)
        return 0;
    fd = data[0] & 1;
    for (i = 0; i < m->n_inputs; i++)
        u[i] = m->input_start[i];
    m->init();
    rt_xcp_init(&xcp, d, fd, check_packet, NULL);
    max_packet = xcp.max_cto; /* classic unless the bus and the A2L are CAN FD */
    while (at + 2 <= size) {
        size_t len = data[at], n;
        const uint8_t mode = data[at + 1];
        rt_frame_t f;
        if (len > size - at - 2)
            len = size - at - 2;
        memset(&f, 0, sizeof f);
        n = len < max_packet ? len : max_packet;
        memcpy(f.data, data + at + 2, n);
        at += 2 + len;
        record++;
        f.id = d->cmd_id;
        f.len = (uint8_t)n;
        f.flags = fd ? RT_FRAME_FD : 0;
        if ((mode & 1) && n >= 8 && d->n_regions > 0) {
            const rt_xcp_region_t *r = &d->regions[f.data[4] % (unsigned)d->n_regions];
            uint32_t a = rt_xcp_address(r->ptr) + (uint32_t)(f.data[5] % 16u) - 4u;
            f.data[4] = (uint8_t)(a & 0xFFu);
            f.data[5] = (uint8_t)((a >> 8) & 0xFFu);
            f.data[6] = (uint8_t)((a >> 16) & 0xFFu);
            f.data[7] = (uint8_t)((a >> 24) & 0xFFu);
        }
        if (rt_xcp_owns(&xcp, &f) == 1)
            rt_xcp_command(&xcp, &f, t_ns);
        check_params(record);
        m->step(u, y);
        t_ns += 1000000;
        rt_xcp_event(&xcp, 0, t_ns);
    }
    return 0;
}
