/* SocketCAN raw backend (CAN_RAW, optional CAN FD).  The only Linux-specific file of the
 * runtime; elsewhere it compiles to a backend that reports it is unavailable. */
#define _DEFAULT_SOURCE 1 /* struct ifreq */
#include "rt_bus.h"

#include <stdio.h>

#if defined(__linux__)

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

static int socketcan_open(rt_bus_t *bus, const char *ifname, char *err, size_t errlen)
{
    struct sockaddr_can addr;
    struct ifreq ifr;
    int fd, on = 1, can_fd = bus->can_fd;

    if (strlen(ifname) >= sizeof ifr.ifr_name) {
        snprintf(err, errlen, "socketcan interface name '%s' is too long", ifname);
        return -1;
    }
    fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd < 0) {
        snprintf(err, errlen, "socket(PF_CAN, SOCK_RAW, CAN_RAW): %s (does this kernel have "
                 "SocketCAN? use --bus udp_multicast otherwise)", strerror(errno));
        return -1;
    }
    memset(&ifr, 0, sizeof ifr);
    memcpy(ifr.ifr_name, ifname, strlen(ifname));
    if (ioctl(fd, SIOCGIFINDEX, &ifr) != 0) {
        snprintf(err, errlen, "socketcan interface '%s': %s", ifname, strerror(errno));
        close(fd);
        return -1;
    }
    if (can_fd && setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0) {
        snprintf(err, errlen, "socketcan interface '%s': CAN FD frames not supported: %s",
                 ifname, strerror(errno));
        close(fd);
        return -1;
    }
    memset(&addr, 0, sizeof addr);
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifr.ifr_ifindex;
    if (bind(fd, (struct sockaddr *)&addr, sizeof addr) != 0 ||
        fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK) != 0) {
        snprintf(err, errlen, "socketcan interface '%s': bind: %s", ifname, strerror(errno));
        close(fd);
        return -1;
    }
    bus->fd = fd;
    bus->can_fd = can_fd;
    return 0;
}

static int socketcan_recv(rt_bus_t *bus, rt_frame_t *frame)
{
    struct canfd_frame cf;
    struct timespec ts;
    ssize_t n = read(bus->fd, &cf, sizeof cf);
    if (n < 0) {
        if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)
            return 0;
        bus->counters.rx_errors++;
        return -1;
    }
    if ((n != (ssize_t)CAN_MTU && n != (ssize_t)CANFD_MTU) || cf.len > RT_FRAME_MAX ||
        (n == (ssize_t)CAN_MTU && cf.len > 8)) {
        bus->counters.malformed++;
        return 2;
    }
    memset(frame, 0, sizeof *frame);
    frame->flags = 0;
    if (cf.can_id & CAN_EFF_FLAG)
        frame->flags |= RT_FRAME_EXTENDED;
    if (cf.can_id & CAN_RTR_FLAG)
        frame->flags |= RT_FRAME_REMOTE;
    if (cf.can_id & CAN_ERR_FLAG)
        frame->flags |= RT_FRAME_ERROR;
    if (n == (ssize_t)CANFD_MTU) {
        frame->flags |= RT_FRAME_FD;
        if (cf.flags & CANFD_BRS)
            frame->flags |= RT_FRAME_BRS;
        if (cf.flags & CANFD_ESI)
            frame->flags |= RT_FRAME_ESI;
    }
    frame->id = cf.can_id & ((cf.can_id & CAN_EFF_FLAG) ? CAN_EFF_MASK : CAN_SFF_MASK);
    frame->len = cf.len;
    memcpy(frame->data, cf.data, cf.len);
    clock_gettime(CLOCK_REALTIME, &ts);
    frame->timestamp = (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
    bus->counters.rx_frames++;
    return 1;
}

static int socketcan_send(rt_bus_t *bus, const rt_frame_t *frame)
{
    struct canfd_frame cf;
    int fd_frame = (frame->flags & RT_FRAME_FD) != 0;
    size_t mtu = fd_frame ? CANFD_MTU : CAN_MTU;
    if ((fd_frame && !bus->can_fd) || !rt_frame_len_valid(frame->len, fd_frame))
        return -1;
    memset(&cf, 0, sizeof cf);
    cf.can_id = frame->id;
    if (frame->flags & RT_FRAME_EXTENDED)
        cf.can_id |= CAN_EFF_FLAG;
    if (frame->flags & RT_FRAME_REMOTE)
        cf.can_id |= CAN_RTR_FLAG;
    cf.len = frame->len;
    if (fd_frame) {
        if (frame->flags & RT_FRAME_BRS)
            cf.flags |= CANFD_BRS;
        if (frame->flags & RT_FRAME_ESI)
            cf.flags |= CANFD_ESI;
    }
    memcpy(cf.data, frame->data, frame->len);
    return write(bus->fd, &cf, mtu) == (ssize_t)mtu ? 0 : -1;
}

#else /* not Linux: no SocketCAN */

static int socketcan_open(rt_bus_t *bus, const char *ifname, char *err, size_t errlen)
{
    (void)bus;
    snprintf(err, errlen, "socketcan interface '%s': SocketCAN exists only on Linux; "
             "use --bus udp_multicast", ifname);
    return -1;
}

static int socketcan_recv(rt_bus_t *bus, rt_frame_t *frame)
{
    (void)bus;
    (void)frame;
    return -1;
}

static int socketcan_send(rt_bus_t *bus, const rt_frame_t *frame)
{
    (void)bus;
    (void)frame;
    return -1;
}

#endif /* __linux__ */

const rt_bus_backend_t rt_socketcan_backend = {
    .name = "socketcan",
    .channel_help = "CAN interface",
    .default_channel = "vcan0",
    .open = socketcan_open,
    .recv = socketcan_recv,
    .send = socketcan_send,
    .close = rt_bus_close_fd,
};
