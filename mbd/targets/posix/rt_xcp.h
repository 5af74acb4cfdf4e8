/* An XCP slave (ASAM MCD-1 XCP 1.x, protocol layer and XCP on CAN) for the mbd POSIX
 * target: calibration of the tunable parameters and synchronous data acquisition (dynamic
 * DAQ lists, timestamps) of the controller's measurements, over the runtime's CAN bus.
 *
 * The master reaches only the memory the A2L describes: the regions of rt_xcp_desc_t
 * (every CHARACTERISTIC and MEASUREMENT, and the GET_ID text).  An address outside them
 * is refused (ERR_ACCESS_DENIED); a write to anything but a CHARACTERISTIC too.  A
 * CHARACTERISTIC changes only through the controller's set_param, once all its bytes have
 * arrived and the value is finite and inside its A2L limits (else ERR_OUT_OF_RANGE and
 * nothing changes).  The runtime hands commands over in its receive phase and calls the
 * DAQ event after the step's outputs are sent, in the loop's one thread: a value is
 * applied between control steps, never torn.
 *
 * All state is in one rt_xcp_t (fixed pools for the DAQ lists, ODTs and entries); nothing
 * is allocated.  Part of the mbd POSIX target runtime. */
#ifndef RT_XCP_H
#define RT_XCP_H

#include <stddef.h>
#include <stdint.h>

#include "rt_bus.h"

#define RT_XCP_MAX_CTO_FD 64      /* CAN FD: one frame per command, response or DTO */
#define RT_XCP_MAX_CTO_CLASSIC 8  /* classic CAN */
#define RT_XCP_MAX_DAQ 16         /* DAQ lists */
#define RT_XCP_MAX_ODT 64         /* ODTs of all DAQ lists (absolute PIDs 0..63) */
#define RT_XCP_MAX_ENTRIES 256    /* ODT entries of all ODTs */
#define RT_XCP_MAX_SEGMENTS 512   /* contiguous pieces the entries resolve to */
#define RT_XCP_MAX_EVENTS 16      /* event channels (one per rate group) */

/* One region of memory the master may reach: a CHARACTERISTIC (param >= 0: writable
 * through set_param, inside [lo, hi]) or a MEASUREMENT / the GET_ID text (param < 0). */
typedef struct {
    const unsigned char *ptr;
    unsigned size;
    int param;      /* index of set_param, or -1: read-only */
    double lo, hi;  /* A2L limits of a CHARACTERISTIC (a float64) */
} rt_xcp_region_t;

/* One DAQ event channel: the step of one rate group. */
typedef struct {
    const char *name;
    double period; /* [s] */
} rt_xcp_event_t;

/* What the per-model glue tells the slave. */
typedef struct {
    uint32_t cmd_id, res_id;   /* CAN identifiers: from the master, from the slave */
    int can_fd;                /* the A2L's XCP on CAN FD (the DBC's frames are CAN FD) */
    const char *id;            /* GET_ID: the A2L's name without extension (the model) */
    int n_regions;
    const rt_xcp_region_t *regions;
    int n_events;
    const rt_xcp_event_t *events;
    /* The controller's set_param: 0, or nonzero when refused. */
    int (*set_param)(int index, double value);
} rt_xcp_desc_t;

/* Send one frame: 0 sent, nonzero not. */
typedef int (*rt_xcp_send_fn)(void *ctx, const rt_frame_t *frame);

/* Counters of the slave (reported in the runtime's statistics). */
typedef struct {
    unsigned long commands;  /* command frames handled (connected or CONNECT) */
    unsigned long errors;    /* error packets sent */
    unsigned long ignored;   /* command frames ignored while disconnected, or empty */
    unsigned long writes;    /* CHARACTERISTIC values applied */
    unsigned long dtos;      /* DAQ packets sent */
    unsigned long dto_lost;  /* DAQ packets the bus did not take */
} rt_xcp_counters_t;

typedef struct {
    uint32_t addr, size;
    unsigned first_segment, n_segments;
} rt_xcp_entry_t;

typedef struct {
    unsigned first_entry, n_entries;
} rt_xcp_odt_t;

typedef struct {
    unsigned first_odt, n_odts;
    uint8_t mode;            /* SET_DAQ_LIST_MODE bits (timestamp) */
    uint16_t event;
    uint8_t prescaler, countdown;
    uint8_t selected, running;
    unsigned long samples;   /* times its event sampled it (sent or not): what a master
                              * that lost none of its DTOs has received */
} rt_xcp_daq_t;

typedef struct {
    const unsigned char *ptr;
    unsigned size;
} rt_xcp_segment_t;

typedef struct {
    const rt_xcp_desc_t *desc;
    rt_xcp_send_fn send;
    void *ctx;
    unsigned max_cto, max_dto;  /* 64 on CAN FD, 8 on classic CAN */
    int can_fd;
    int connected;
    uint32_t mta;               /* memory transfer address (extension 0) */
    /* the one CHARACTERISTIC written in pieces (classic CAN: 8 bytes need two DOWNLOADs) */
    int pending_region;         /* -1: none */
    unsigned char pending[8];
    unsigned pending_mask;
    /* dynamic DAQ */
    int daq_state;              /* allocation sequence: 0 free, 1 lists, 2 ODTs, 3 entries */
    unsigned n_daq, n_odt, n_entries, n_segments;
    rt_xcp_daq_t daq[RT_XCP_MAX_DAQ];
    rt_xcp_odt_t odt[RT_XCP_MAX_ODT];
    rt_xcp_entry_t entry[RT_XCP_MAX_ENTRIES];
    rt_xcp_segment_t segment[RT_XCP_MAX_SEGMENTS];
    int ptr_set;                /* SET_DAQ_PTR done */
    unsigned ptr_daq, ptr_odt, ptr_entry;
    int daq_running;
    rt_xcp_counters_t counters;
} rt_xcp_t;

/* Start the slave disconnected.  can_fd: the bus carries CAN FD; the slave speaks XCP on
 * CAN FD (MAX_CTO/MAX_DTO 64) when the bus does and the A2L says so (desc->can_fd), else
 * classic XCP on CAN (8), as the A2L's PROTOCOL_LAYER declares. */
void rt_xcp_init(rt_xcp_t *x, const rt_xcp_desc_t *desc, int can_fd, rt_xcp_send_fn send,
                 void *ctx);
/* 1 for a frame from the master (give it to rt_xcp_command), 2 for one of the slave's own
 * (its echo on the bus), 0 for any other. */
int rt_xcp_owns(const rt_xcp_t *x, const rt_frame_t *frame);
/* Handle one command frame at time t_ns (the runtime's clock) and send the response. */
void rt_xcp_command(rt_xcp_t *x, const rt_frame_t *frame, long long t_ns);
/* The event channel `event` happened at t_ns: sample and send its running DAQ lists. */
void rt_xcp_event(rt_xcp_t *x, unsigned event, long long t_ns);
/* The XCP address of a location (the low 32 bits of its address; exact in the non-PIE
 * target, where every static object lies below 4 GiB). */
uint32_t rt_xcp_address(const void *p);

#endif
