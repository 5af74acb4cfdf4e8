"""Benchmark of the target's XCP slave: SHORT_UPLOAD round trip and DAQ cost per step.

Runs, in one private network namespace (``unshare -n``, loopback multicast only):

1. the round-trip time of SHORT_UPLOAD (8 bytes, a CHARACTERISTIC) to the PI test
   controller's ``pi_rt`` in lock-step over udp_multicast, through pyxcp's master, and,
   in the same run as its baseline, the same command frame sent and its response read
   with python-can alone (what the bus and the slave cost without pyxcp);
2. the cost of synchronous DAQ per control step in the target, in ns: a C loop over the
   generated step alone against the step followed by the DAQ event with one DAQ list of
   the four MEASUREMENTs (r, y, u, integral) configured through the slave's own commands,
   its DTO handed to (a) a sink that drops it (sampling and packing only) and (b) the
   udp_multicast backend (one datagram per step).  Thread CPU time, minimum over repeats,
   the loops alternate so that both see the same machine load.

    .venv/bin/python bench/bench_xcp.py [--round-trips 500] [--steps 20000] [--repeats 15]

Shared machines have millisecond hiccups: read the numbers, do not assert on them.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "targets"))

SETUP = (
    "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && "
    'exec "$@"'
)
CHANNEL, PORT = "239.74.163.2", 43113

_DAQ_LOOP_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "rt_model.h"
#include "rt_xcp.h"

static rt_xcp_t xcp;
static rt_bus_t bus;
static int use_bus;
static int sink(void *ctx, const rt_frame_t *f)
{
    (void)ctx;
    return use_bus ? rt_bus_send(&bus, f) : 0;
}

static void command(const unsigned char *c, unsigned n)
{
    rt_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = rt_model.xcp->cmd_id;
    f.flags = RT_FRAME_FD;
    f.len = (uint8_t)n;
    memcpy(f.data, c, n);
    rt_xcp_command(&xcp, &f, 0);
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

int main(int argc, char **argv)
{
    static double u[256], y[256];
    const rt_xcp_desc_t *d = rt_model.xcp;
    long steps = atol(argv[1]), k;
    int repeats = atoi(argv[2]), r, i, n_meas = 0;
    double best_step = 1e30, best_daq = 1e30;
    char err[160];
    use_bus = argc > 3;
    if (use_bus && rt_bus_open(&bus, rt_bus_find(rt_bus_backends, "udp_multicast"),
                               "239.74.163.2", 43113, 1, err, sizeof err) != 0) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    for (i = 0; i < rt_model.n_inputs; i++)
        u[i] = 0.1 * (i + 1);
    rt_model.init();
    rt_xcp_init(&xcp, d, 1, sink, NULL);
    {
        unsigned char c[8] = {0xFF, 0};
        command(c, 2);
    }
    {
        static const unsigned char seq[][8] = {
            {0xD6}, {0xD5, 0, 1, 0}, {0xD4, 0, 0, 0, 1}, {0xD3, 0, 0, 0, 0, 4},
            {0xE2, 0, 0, 0, 0, 0},
        };
        static const unsigned lens[] = {1, 4, 5, 6, 6};
        for (i = 0; i < 5; i++)
            command(seq[i], lens[i]);
    }
    for (i = 0; i < d->n_regions && n_meas < 4; i++) {
        unsigned char c[8] = {0xE1, 0xFF, 8, 0};
        uint32_t a;
        if (d->regions[i].param >= 0)
            continue;
        a = rt_xcp_address(d->regions[i].ptr);
        c[4] = (unsigned char)(a & 0xFF);
        c[5] = (unsigned char)((a >> 8) & 0xFF);
        c[6] = (unsigned char)((a >> 16) & 0xFF);
        c[7] = (unsigned char)((a >> 24) & 0xFF);
        command(c, 8);
        n_meas++;
    }
    {
        unsigned char mode[8] = {0xE0, 0x10, 0, 0, 0, 0, 1, 0}, start[4] = {0xDE, 2, 0, 0};
        unsigned char synch[2] = {0xDD, 1};
        command(mode, 8);
        command(start, 4);
        command(synch, 2);
    }
    if (n_meas != 4 || xcp.counters.errors != 0 || !xcp.daq_running) {
        fprintf(stderr, "DAQ setup failed: %d measurements, %lu errors\n", n_meas,
                xcp.counters.errors);
        return 1;
    }
    for (r = 0; r < repeats; r++) {
        double t0 = now(), t1, t2;
        for (k = 0; k < steps; k++) {
            u[0] = (double)(k & 15);
            rt_model.step(u, y);
        }
        t1 = now();
        for (k = 0; k < steps; k++) {
            u[0] = (double)(k & 15);
            rt_model.step(u, y);
            rt_xcp_event(&xcp, 0, (long long)k * 1000000LL);
        }
        t2 = now();
        if ((t1 - t0) / steps < best_step)
            best_step = (t1 - t0) / steps;
        if ((t2 - t1) / steps < best_daq)
            best_daq = (t2 - t1) / steps;
    }
    printf("%.3f %.3f %lu %lu\n", best_step, best_daq, xcp.counters.dtos, xcp.counters.dto_lost);
    if (use_bus)
        rt_bus_close(&bus);
    return 0;
}
"""


def daq_cost(result, work: Path, steps: int, repeats: int) -> dict[str, tuple[float, float]]:
    """(step alone, step + DAQ) ns per step, with the DTO dropped and sent on the bus."""
    from mbd.codegen import toolchain
    from mbd.targets.posix.build import RUNTIME_SOURCES, TARGET_CFLAGS

    src = work / "daq_loop.c"
    src.write_text(_DAQ_LOOP_C)
    runtime = result.outdir / "runtime"
    exe = toolchain.compile(
        [*(runtime / s for s in RUNTIME_SOURCES), src, *result.sources],
        work / "daq_loop",
        kind="executable",
        flags=[*TARGET_CFLAGS, "-O2"],
        include_dirs=result.include_dirs,
        libs=("-lpthread",),
    )
    out = {}
    for label, extra in (("dropped", []), ("udp_multicast", ["bus"])):
        proc = subprocess.run(
            [str(exe), str(steps), str(repeats), *extra], capture_output=True, text=True
        )
        if proc.returncode != 0:
            raise SystemExit(f"bench_xcp: DAQ loop failed: {proc.stderr.strip()}")
        step_ns, daq_ns, sent, lost = proc.stdout.split()
        out[label] = (float(step_ns), float(daq_ns), int(sent), int(lost))
    return out


def master():
    from pyxcp.config import General, Transport
    from pyxcp.master import Master
    from traitlets.config import Config

    c = Config()
    c.General.disable_error_handling = True
    c.Transport.layer = "CAN"
    c.Transport.Can.interface = "udp_multicast"
    c.Transport.Can.channel = CHANNEL
    c.Transport.Can.Udp_Multicast.port = PORT
    c.Transport.Can.can_id_master = 0x7F0
    c.Transport.Can.can_id_slave = 0x7F1
    c.Transport.Can.fd = True
    config = types.SimpleNamespace(general=General(config=c), transport=Transport(config=c))
    return Master("can", config)


def summary(samples: list[float]) -> str:
    s = sorted(samples)
    p99 = s[min(len(s) - 1, round(0.99 * len(s)))]
    return f"min {s[0]:7.1f} us  p50 {statistics.median(s):7.1f} us  p99 {p99:7.1f} us"


def round_trips(result, n: int, work: Path) -> tuple[list[float], list[float]]:
    """SHORT_UPLOAD round trips in us: through pyxcp, and with python-can alone."""
    import can
    from rt_support import start_target

    from mbd.calibration.elf import ElfImage

    with ElfImage(result.executable) as image:
        address = image.address("instance", f"{result.name}_rt_glue.c", "params.Kp").address
    command = bytes([0xF4, 8, 0, 0]) + struct.pack("<I", address)
    stats = str(work / "stats.json")
    proc = start_target(result.executable, "--lockstep", "--priority", "0", "--stats", stats)
    try:
        with master() as x:
            x.connect()
            via_pyxcp = []
            for _ in range(n):
                t0 = time.perf_counter()
                x.shortUpload(8, address, 0)
                via_pyxcp.append(1e6 * (time.perf_counter() - t0))
            x.disconnect()
        bus = can.Bus(interface="udp_multicast", channel=CHANNEL, port=PORT)
        try:
            bus.send(
                can.Message(
                    arbitration_id=0x7F0, data=b"\xff\x00", is_fd=True, is_extended_id=False
                )
            )
            bus.recv(2.0)
            raw = []
            msg = can.Message(arbitration_id=0x7F0, data=command, is_fd=True, is_extended_id=False)
            for _ in range(n):
                t0 = time.perf_counter()
                bus.send(msg)
                while True:
                    reply = bus.recv(2.0)
                    if reply is None:
                        raise SystemExit("bench_xcp: no response to SHORT_UPLOAD")
                    if reply.arbitration_id == 0x7F1:
                        break
                raw.append(1e6 * (time.perf_counter() - t0))
        finally:
            bus.shutdown()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(30)
    return via_pyxcp, raw


def main_inside(args: argparse.Namespace) -> None:
    import logging

    from rt_support import pi_controller

    from mbd.targets.posix.build import build

    logging.getLogger("pyxcp").setLevel(logging.ERROR)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        result = build(pi_controller(), work / "pi")
        print(f"SHORT_UPLOAD round trip over udp_multicast, {args.round_trips} each")
        via_pyxcp, raw = round_trips(result, args.round_trips, work)
        print(f"  pyxcp master:       {summary(via_pyxcp)}")
        print(f"  python-can alone:   {summary(raw)}  (baseline)")
        print(f"  ratio (p50): {statistics.median(via_pyxcp) / statistics.median(raw):.2f}x")
        print(f"\nDAQ per step, 4 float64 MEASUREMENTs, {args.steps} steps x {args.repeats}")
        costs = daq_cost(result, work, args.steps, args.repeats)
        for label, (step_ns, daq_ns, sent, lost) in costs.items():
            print(
                f"  DTO {label:14s} step {step_ns:8.1f} ns, step + DAQ {daq_ns:8.1f} ns: "
                f"DAQ {daq_ns - step_ns:8.1f} ns per step ({daq_ns / step_ns:.2f}x); "
                f"DTOs {sent}, not taken {lost}"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--round-trips", type=int, default=500, help="SHORT_UPLOADs per master")
    ap.add_argument("--steps", type=int, default=20000, help="steps per timed loop")
    ap.add_argument("--repeats", type=int, default=15, help="timed loops (minimum kept)")
    args = ap.parse_args()
    if os.environ.get("MBD_BENCH_NETNS") == "1":
        main_inside(args)
        return
    unshare = ["unshare", "-n"] if os.geteuid() == 0 else ["unshare", "-rn"]
    cmd = [*unshare, "sh", "-c", SETUP, "sh", sys.executable, *sys.argv]
    sys.exit(subprocess.call(cmd, env={**os.environ, "MBD_BENCH_NETNS": "1"}))


if __name__ == "__main__":
    main()
