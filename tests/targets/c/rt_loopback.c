/* A CAN backend for the tests, in the shape of the ones the runtime ships: every frame
 * sent comes back to recv, in order, through a pipe that poll(2) watches (the frames
 * stay in a ring of this file).  At close it prints how many frames it carried, so a
 * test can compare its count with the runtime's statistics. */
#include "rt_bus.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#define RING 64

static rt_frame_t ring[RING];
static unsigned head, tail;
static unsigned long sent, delivered;
static int wake[2] = {-1, -1}; /* one byte in the pipe per frame in the ring */

static int loop_open(rt_bus_t *bus, const char *channel, char *err, size_t errlen)
{
    if (strcmp(channel, "self") != 0) {
        snprintf(err, errlen, "loopback channel '%s' is not 'self'", channel);
        return -1;
    }
    if (pipe(wake) != 0) {
        snprintf(err, errlen, "loopback: pipe: %s", strerror(errno));
        return -1;
    }
    if (fcntl(wake[0], F_SETFL, O_NONBLOCK) != 0 || fcntl(wake[1], F_SETFL, O_NONBLOCK) != 0) {
        snprintf(err, errlen, "loopback: fcntl: %s", strerror(errno));
        close(wake[0]);
        close(wake[1]);
        return -1;
    }
    bus->fd = wake[0];
    return 0;
}

static int loop_recv(rt_bus_t *bus, rt_frame_t *frame)
{
    char byte;
    if (read(bus->fd, &byte, 1) != 1)
        return 0;
    *frame = ring[tail++ % RING];
    delivered++;
    bus->counters.rx_frames++;
    return 1;
}

static int loop_send(rt_bus_t *bus, const rt_frame_t *frame)
{
    (void)bus;
    if (head - tail == RING || write(wake[1], "f", 1) != 1)
        return -1; /* the ring is full: the frame is lost, as on a full queue */
    ring[head++ % RING] = *frame;
    sent++;
    return 0;
}

static void loop_close(rt_bus_t *bus)
{
    fprintf(stderr, "loopback: %lu sent, %lu delivered\n", sent, delivered);
    close(wake[1]);
    rt_bus_close_fd(bus);
}

const rt_bus_backend_t rt_loopback_backend = {
    .name = "loopback",
    .channel_help = "'self'",
    .default_channel = "self",
    .open = loop_open,
    .recv = loop_recv,
    .send = loop_send,
    .close = loop_close,
};
