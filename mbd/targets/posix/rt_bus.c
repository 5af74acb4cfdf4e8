/* The CAN interface: dispatch to the backend of a bus and what all backends share. */
#include "rt_bus.h"

#include <errno.h>
#include <poll.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

int rt_frame_len_valid(unsigned len, int fd)
{
    if (!fd)
        return len <= 8u;
    return len <= 8u || len == 12u || len == 16u || len == 20u || len == 24u || len == 32u ||
           len == 48u || len == 64u;
}

const rt_bus_backend_t *rt_bus_find(const rt_bus_backend_t *const *backends, const char *name)
{
    for (; *backends != NULL; backends++)
        if (strcmp((*backends)->name, name) == 0)
            return *backends;
    return NULL;
}

int rt_bus_open(rt_bus_t *bus, const rt_bus_backend_t *backend, const char *channel, int port,
                int can_fd, char *err, size_t errlen)
{
    bus->backend = backend;
    bus->fd = -1;
    bus->can_fd = can_fd;
    bus->port = port;
    bus->group = 0;
    bus->counters.rx_frames = bus->counters.tx_frames = bus->counters.tx_errors = 0;
    bus->counters.malformed = bus->counters.rx_errors = 0;
    return backend->open(bus, channel, err, errlen);
}

int rt_bus_wait(rt_bus_t *bus, long timeout_ns)
{
    struct pollfd p;
    int ms, rc;
    p.fd = bus->fd;
    p.events = POLLIN;
    p.revents = 0;
    ms = timeout_ns < 0 ? -1 : (int)((timeout_ns + 999999L) / 1000000L);
    rc = poll(&p, 1, ms);
    if (rc < 0)
        return errno == EINTR ? 0 : -1;
    return rc > 0 ? 1 : 0;
}

int rt_bus_recv(rt_bus_t *bus, rt_frame_t *frame) { return bus->backend->recv(bus, frame); }

int rt_bus_send(rt_bus_t *bus, const rt_frame_t *frame)
{
    int rc = bus->backend->send(bus, frame);
    if (rc == 0)
        bus->counters.tx_frames++;
    else
        bus->counters.tx_errors++;
    return rc;
}

void rt_bus_close(rt_bus_t *bus)
{
    if (bus->fd >= 0)
        bus->backend->close(bus);
    bus->fd = -1;
}

void rt_bus_close_fd(rt_bus_t *bus)
{
    close(bus->fd);
    bus->fd = -1;
}
