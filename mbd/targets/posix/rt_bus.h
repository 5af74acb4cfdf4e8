/* One small CAN interface over a table of backends (rt_bus_backend_t): SocketCAN raw and
 * python-can's udp_multicast wire format here.  Part of the mbd POSIX target runtime. */
#ifndef RT_BUS_H
#define RT_BUS_H

#include <stddef.h>
#include <stdint.h>

#define RT_FRAME_MAX 64 /* CAN FD payload */

enum {
    RT_FRAME_EXTENDED = 1u << 0, /* 29-bit identifier */
    RT_FRAME_FD = 1u << 1,       /* CAN FD frame */
    RT_FRAME_BRS = 1u << 2,      /* CAN FD bit rate switch */
    RT_FRAME_ESI = 1u << 3,      /* CAN FD error state indicator */
    RT_FRAME_REMOTE = 1u << 4,   /* remote transmission request */
    RT_FRAME_ERROR = 1u << 5     /* error frame */
};

typedef struct {
    uint32_t id;     /* arbitration identifier */
    uint8_t len;     /* payload length in bytes */
    uint8_t flags;   /* RT_FRAME_* */
    double timestamp; /* seconds (receive time, or send time for transmitted frames) */
    uint8_t data[RT_FRAME_MAX];
} rt_frame_t;

typedef struct rt_bus rt_bus_t;

/* Bus counters: filled by the backends, reported in the statistics. */
typedef struct {
    unsigned long rx_frames;    /* well-formed frames received */
    unsigned long tx_frames;    /* frames sent (counted by rt_bus_send) */
    unsigned long tx_errors;    /* send calls that failed (counted by rt_bus_send) */
    unsigned long malformed;    /* datagrams/frames that did not decode */
    unsigned long rx_errors;    /* receive calls that failed (other than "nothing there") */
} rt_bus_counters_t;

/* A CAN backend: one transport the runtime can send and receive frames on.
 *
 * A backend is one C file that defines one rt_bus_backend_t with external linkage, and
 * one entry (its --bus name, that file, the name of the definition) in BUS_BACKENDS of
 * mbd/targets/posix/backends.py; the build compiles the file and lists the definition
 * in rt_bus_backends[] (the per-model glue).  The runtime calls it only through
 * rt_bus_open/_wait/_recv/_send/_close below, which own the parts every backend shares
 * (the counters of sent frames, poll(2) on the descriptor).  All operations are
 * non-blocking and allocation-free. */
typedef struct {
    const char *name;            /* --bus NAME; also "backend" in the statistics */
    const char *channel_help;    /* what --channel names, for --help */
    const char *default_channel; /* --channel when none is given */
    /* Open the bus on channel with bus->port and bus->can_fd as given (a backend may
     * set can_fd to what it provides) and set bus->fd to a non-blocking descriptor that
     * poll(2) reports readable when recv has something.  0, or -1 with a one-line
     * message in err (nothing left open). */
    int (*open)(rt_bus_t *bus, const char *channel, char *err, size_t errlen);
    /* Receive one frame without blocking: 1 got a frame (counted in rx_frames), 0
     * nothing pending, 2 consumed a malformed datagram/frame (counted in malformed; more
     * may be pending), -1 error (counted in rx_errors). */
    int (*recv)(rt_bus_t *bus, rt_frame_t *frame);
    /* Send one frame without blocking: 0 sent, -1 not sent (a frame the bus cannot
     * carry, a full queue, an interface that is down). */
    int (*send)(rt_bus_t *bus, const rt_frame_t *frame);
    /* Release what open acquired (rt_bus_close_fd when that is the descriptor). */
    void (*close)(rt_bus_t *bus);
} rt_bus_backend_t;

struct rt_bus {
    const rt_bus_backend_t *backend;
    int fd;         /* the descriptor rt_bus_wait polls; -1 when closed */
    int can_fd;     /* CAN FD enabled */
    int port;       /* --port (udp_multicast: the UDP port) */
    uint32_t group; /* udp_multicast: IPv4 group, network byte order */
    rt_bus_counters_t counters;
};

/* The backends this executable was built with, NULL-terminated; the first is the
 * default.  Defined by the per-model glue from BUS_BACKENDS. */
extern const rt_bus_backend_t *const rt_bus_backends[];

/* The backend called name in the NULL-terminated table backends, or NULL. */
const rt_bus_backend_t *rt_bus_find(const rt_bus_backend_t *const *backends, const char *name);
/* Open a bus on backend.  channel: the backend's channel (e.g. its default_channel).
 * Returns 0, or -1 with a message written to err. */
int rt_bus_open(rt_bus_t *bus, const rt_bus_backend_t *backend, const char *channel, int port,
                int can_fd, char *err, size_t errlen);
/* Wait up to timeout_ns (0: poll, <0: forever) until a frame can be read.
 * Returns 1 when readable, 0 on timeout or interruption, -1 on error. */
int rt_bus_wait(rt_bus_t *bus, long timeout_ns);
/* Receive one frame without blocking (see rt_bus_backend_t.recv). */
int rt_bus_recv(rt_bus_t *bus, rt_frame_t *frame);
/* Send one frame: 0 ok, -1 error (counted). */
int rt_bus_send(rt_bus_t *bus, const rt_frame_t *frame);
void rt_bus_close(rt_bus_t *bus);
/* close(bus->fd): the close operation of a backend whose only resource is its socket. */
void rt_bus_close_fd(rt_bus_t *bus);

/* Valid CAN FD payload lengths are 0..8, 12, 16, 20, 24, 32, 48, 64. */
int rt_frame_len_valid(unsigned len, int fd);

#endif
