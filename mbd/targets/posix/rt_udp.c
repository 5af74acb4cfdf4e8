/* udp_multicast backend: python-can's wire format over an IPv4 multicast group.
 * The socket joins the group on loopback with TTL 1, so frames never leave the host. */
/* ip_mreq and IP_MULTICAST_* are BSD socket API beyond POSIX.1-2008 */
#define _DEFAULT_SOURCE 1
#include "rt_bus.h"
#include "rt_msgpack.h"

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

static double now_realtime(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int udp_open(rt_bus_t *bus, const char *group, char *err, size_t errlen)
{
    int port = bus->port;
    struct in_addr grp, lo;
    struct sockaddr_in addr;
    struct ip_mreq mreq;
    unsigned char ttl = 1, loop = 1;
    int one = 1, fd;

    if (inet_pton(AF_INET, group, &grp) != 1 || (ntohl(grp.s_addr) >> 28) != 0xeu) {
        snprintf(err, errlen, "udp_multicast channel '%s' is not an IPv4 multicast group "
                 "(224.0.0.0/4), e.g. 239.74.163.2", group);
        return -1;
    }
    if (port <= 0 || port > 65535) {
        snprintf(err, errlen, "udp_multicast port %d is out of range 1..65535", port);
        return -1;
    }
    fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) {
        snprintf(err, errlen, "socket(AF_INET, SOCK_DGRAM): %s", strerror(errno));
        return -1;
    }
    lo.s_addr = htonl(INADDR_LOOPBACK);
    memset(&addr, 0, sizeof addr);
    addr.sin_family = AF_INET;
    addr.sin_port = htons((unsigned short)port);
    addr.sin_addr.s_addr = htonl(INADDR_ANY);
    mreq.imr_multiaddr = grp;
    mreq.imr_interface = lo;
    if (setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) != 0 ||
#ifdef SO_REUSEPORT
        setsockopt(fd, SOL_SOCKET, SO_REUSEPORT, &one, sizeof one) != 0 ||
#endif
        setsockopt(fd, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof ttl) != 0 ||
        setsockopt(fd, IPPROTO_IP, IP_MULTICAST_LOOP, &loop, sizeof loop) != 0 ||
        setsockopt(fd, IPPROTO_IP, IP_MULTICAST_IF, &lo, sizeof lo) != 0 ||
        bind(fd, (struct sockaddr *)&addr, sizeof addr) != 0 ||
        setsockopt(fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mreq, sizeof mreq) != 0 ||
        fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK) != 0) {
        snprintf(err, errlen, "udp_multicast group %s port %d on loopback: %s "
                 "(is loopback up with multicast and a route to 224.0.0.0/4?)",
                 group, port, strerror(errno));
        close(fd);
        return -1;
    }
    bus->fd = fd;
    bus->group = grp.s_addr;
    bus->can_fd = 1;
    return 0;
}

static int udp_recv(rt_bus_t *bus, rt_frame_t *frame)
{
    unsigned char buf[4096];
    ssize_t n = recv(bus->fd, buf, sizeof buf, 0);
    if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)
            return 0;
        bus->counters.rx_errors++;
        return -1;
    }
    if (rt_msgpack_decode(buf, (size_t)n, frame) != 0) {
        bus->counters.malformed++;
        return 2;
    }
    bus->counters.rx_frames++;
    return 1;
}

static int udp_send(rt_bus_t *bus, const rt_frame_t *frame)
{
    unsigned char buf[RT_MSGPACK_MAX];
    struct sockaddr_in dst;
    rt_frame_t f = *frame;
    size_t n;
    f.timestamp = now_realtime();
    n = rt_msgpack_encode(&f, buf, sizeof buf);
    if (n == 0)
        return -1;
    memset(&dst, 0, sizeof dst);
    dst.sin_family = AF_INET;
    dst.sin_port = htons((unsigned short)bus->port);
    dst.sin_addr.s_addr = bus->group;
    return sendto(bus->fd, buf, n, 0, (struct sockaddr *)&dst, sizeof dst) == (ssize_t)n ? 0
                                                                                          : -1;
}

const rt_bus_backend_t rt_udp_backend = {
    .name = "udp_multicast",
    .channel_help = "multicast group",
    .default_channel = "239.74.163.2",
    .open = udp_open,
    .recv = udp_recv,
    .send = udp_send,
    .close = rt_bus_close_fd,
};
