/* The real-time loop of an mbd controller on POSIX.1-2008. */
#include "rt_runtime.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "rt_log.h"
#include "rt_stats.h"
#include "rt_xcp.h"

#define NS_PER_S 1000000000LL
/* The accepted periods and durations keep every nanosecond count of the loop (instants
 * since start, up to the duration plus one period) far inside int64 (292 years). */
#define PERIOD_FLOOR_S 1e-6 /* no cycle (wake, receive, step, send) is shorter than 1 us */
#define PERIOD_MAX_S 3600.0 /* no control loop samples slower than once an hour */
#define DURATION_MAX_S 1e9  /* about 31.7 years; also the bound of a run without --duration */
#define MAX_IO 256     /* inputs or outputs of one controller */
#define MAX_FRAMES 64  /* sensor or output frames of one controller */
#define MAX_RX_PER_CYCLE 512 /* frames read per cycle at most: a flood cannot stall the loop */

static volatile sig_atomic_t stop_signal = 0;

static void on_signal(int sig) { stop_signal = sig; }

int rt_saturate(double *v, double lo, double hi)
{
    if (*v != *v) { /* NaN */
        *v = lo == lo ? lo : hi == hi ? hi : 0.0;
        return 1;
    }
    if (lo == lo && *v < lo) {
        *v = lo;
        return 1;
    }
    if (hi == hi && *v > hi) {
        *v = hi;
        return 1;
    }
    return 0;
}

/* ------------------------------------------------------------------ options */

static void usage(const rt_model_t *m, const rt_bus_backend_t *const *backends, FILE *out)
{
    const rt_bus_backend_t *const *b;
    fprintf(out,
            "usage: %s_rt [options]\n"
            "Real-time controller '%s' (sample period %g s, %d inputs, %d outputs) on CAN.\n"
            "\n"
            "  --period S          cycle period in seconds (default: the model's %g), at least "
            "the clock's\n"
            "                      resolution and 1e-6 s, at most 3600 s\n",
            m->name, m->name, m->ts, m->n_inputs, m->n_outputs, m->ts);
    fprintf(out, "  --bus B             ");
    for (b = backends; *b != NULL; b++)
        fprintf(out, "%s%s%s", (*b)->name, b == backends ? " (default)" : "",
                b[1] == NULL ? "\n" : b[2] == NULL ? " or " : ", ");
    fprintf(out, "  --channel C         ");
    for (b = backends; *b != NULL; b++)
        fprintf(out, "%s (default %s)%s", (*b)->channel_help, (*b)->default_channel,
                b[1] == NULL ? "\n" : b[2] == NULL ? " or " : ", ");
    fprintf(out,
            "  --port P            udp_multicast port 1..65535 (default 43113)\n"
            "  --no-fd             socketcan: classic CAN only (the DBC must fit 8 bytes)\n"
            "  --duration S        stop after S seconds, at most 1e9 (default 0: until "
            "SIGINT/SIGTERM)\n"
            "  --log PATH          write every cycle's inputs and outputs as CSV\n"
            "  --priority N        SCHED_FIFO priority 1..99 (default 80; 0: normal "
            "scheduling)\n"
            "  --cpu N             pin the loop to CPU N (default: any)\n"
            "  --watchdog N        cycles without sensor frames before the outputs go to "
            "their safe values,\n"
            "                      1..1000000 (default 10)\n"
            "  --overrun P         overrun policy: skip (default) or catch-up\n"
            "  --stats PATH        statistics JSON written at exit (default %s_stats.json)\n"
            "  --lockstep          no sleeping: one step per complete set of sensor frames, "
            "then send the outputs (HIL/SIL)\n"
            "  --info              print the model's facts (I/O, parameters after init(), "
            "memory) as JSON and exit\n"
            "  --help              this text\n",
            m->name);
}

static int parse_double(const char *s, double *out)
{
    char *end;
    errno = 0;
    *out = strtod(s, &end);
    return errno == 0 && end != s && *end == '\0' && isfinite(*out) ? 0 : -1;
}

/* The shortest period the runtime accepts: 1 us, or the clock's resolution if coarser. */
static double period_floor(void)
{
    struct timespec res;
    double floor_s = PERIOD_FLOOR_S;
    if (clock_getres(CLOCK_MONOTONIC, &res) == 0) {
        double r = (double)res.tv_sec + 1e-9 * (double)res.tv_nsec;
        if (r > floor_s)
            floor_s = r;
    }
    return floor_s;
}

/* Why a period is refused, or NULL; why_buf holds the text. */
static const char *check_period(double period, char *why_buf, size_t len)
{
    double floor_s = period_floor();
    if (!(period >= floor_s)) {
        snprintf(why_buf, len, "below %g s, the shortest period this runtime accepts "
                 "(the clock's resolution or 1 us)", floor_s);
        return why_buf;
    }
    if (period > PERIOD_MAX_S) {
        snprintf(why_buf, len, "above %g s, the longest period this runtime accepts",
                 PERIOD_MAX_S);
        return why_buf;
    }
    return NULL;
}

static int parse_int(const char *s, int *out)
{
    char *end;
    long v;
    errno = 0;
    v = strtol(s, &end, 10);
    if (errno != 0 || end == s || *end != '\0' || v < -1000000L || v > 1000000L)
        return -1;
    *out = (int)v;
    return 0;
}

static void print_names(FILE *out, const char *const *names, int n)
{
    int i;
    fputc('[', out);
    for (i = 0; i < n; i++)
        fprintf(out, "%s\"%s\"", i ? ", " : "", names[i]);
    fputc(']', out);
}

static unsigned long runtime_bytes(void);

/* The tunable parameters as init() leaves them, {"name": value, ...}: the defaults the
 * target runs with, which HIL compares with the model's (%.17g reads back exactly). */
static void print_params(FILE *out, const rt_model_t *m)
{
    int i;
    double v;
    m->init();
    fputc('{', out);
    for (i = 0; i < m->n_params; i++) {
        if (m->get_param(i, &v) != 0 || !isfinite(v))
            v = NAN; /* printed as null: no number to compare */
        fprintf(out, "%s\"%s\": ", i ? ", " : "", m->param_names[i]);
        if (v == v)
            fprintf(out, "%.17g", v);
        else
            fputs("null", out);
    }
    fputc('}', out);
}

static void print_info(const rt_model_t *m)
{
    printf("{\"model\": \"%s\", \"ts\": %.17g, \"inputs\": ", m->name, m->ts);
    print_names(stdout, m->input_names, m->n_inputs);
    printf(", \"outputs\": ");
    print_names(stdout, m->output_names, m->n_outputs);
    printf(", \"params\": ");
    print_params(stdout, m);
    printf(", \"rx_frames\": %d, \"tx_frames\": %d, \"model_bytes\": %lu, "
           "\"runtime_static_bytes\": %lu}\n",
           m->n_rx, m->n_tx, (unsigned long)m->model_bytes, runtime_bytes());
}

int rt_parse_options(const rt_model_t *m, const rt_bus_backend_t *const *backends, int argc,
                     char **argv, rt_options_t *o)
{
    char why_buf[160];
    int i;
    memset(o, 0, sizeof *o);
    o->bus = backends[0];
    o->port = 43113;
    o->can_fd = 1;
    o->priority = 80;
    o->cpu = -1;
    o->watchdog = 10;
    o->overrun = RT_OVERRUN_SKIP;
    for (i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        const char *why = NULL;
        int bad = 0, used = 1;
        if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
            usage(m, backends, stdout);
            return 1;
        } else if (strcmp(a, "--info") == 0) {
            print_info(m);
            return 1;
        } else if (strcmp(a, "--lockstep") == 0) {
            o->lockstep = 1;
            used = 0;
        } else if (strcmp(a, "--no-fd") == 0) {
            o->can_fd = 0;
            used = 0;
        } else if (v == NULL) {
            fprintf(stderr, "%s_rt: option '%s' needs a value (or is unknown; see --help)\n",
                    m->name, a);
            return -1;
        } else if (strcmp(a, "--period") == 0) {
            bad = parse_double(v, &o->period) != 0;
            if (!bad)
                why = check_period(o->period, why_buf, sizeof why_buf);
        } else if (strcmp(a, "--bus") == 0) {
            const rt_bus_backend_t *backend = rt_bus_find(backends, v);
            if (backend != NULL)
                o->bus = backend;
            else
                bad = 1;
        } else if (strcmp(a, "--channel") == 0) {
            o->channel = v;
        } else if (strcmp(a, "--port") == 0) {
            bad = parse_int(v, &o->port) != 0 || o->port < 1 || o->port > 65535;
        } else if (strcmp(a, "--duration") == 0) {
            bad = parse_double(v, &o->duration) != 0 || o->duration < 0.0;
            if (!bad && o->duration > DURATION_MAX_S)
                why = "above 1e9 s (about 31.7 years), the longest run whose nanosecond "
                      "count is safe; 0 runs until SIGINT/SIGTERM";
        } else if (strcmp(a, "--log") == 0) {
            o->log_path = v;
        } else if (strcmp(a, "--priority") == 0) {
            bad = parse_int(v, &o->priority) != 0 || o->priority < 0 || o->priority > 99;
        } else if (strcmp(a, "--cpu") == 0) {
            bad = parse_int(v, &o->cpu) != 0 || o->cpu < 0;
        } else if (strcmp(a, "--watchdog") == 0) {
            bad = parse_int(v, &o->watchdog) != 0 || o->watchdog < 1;  /* parse_int: <= 1e6 */
        } else if (strcmp(a, "--overrun") == 0) {
            if (strcmp(v, "skip") == 0)
                o->overrun = RT_OVERRUN_SKIP;
            else if (strcmp(v, "catch-up") == 0)
                o->overrun = RT_OVERRUN_CATCH_UP;
            else
                bad = 1;
        } else if (strcmp(a, "--stats") == 0) {
            o->stats_path = v;
        } else {
            fprintf(stderr, "%s_rt: unknown option '%s' (see --help)\n", m->name, a);
            return -1;
        }
        if (bad || why) {
            fprintf(stderr, "%s_rt: bad value '%s' for %s%s%s (see --help)\n", m->name, v, a,
                    why ? ": " : "", why ? why : "");
            return -1;
        }
        i += used;
    }
    if (o->period == 0.0) {
        const char *why = check_period(m->ts, why_buf, sizeof why_buf);
        o->period = m->ts;
        if (why) {
            fprintf(stderr, "%s_rt: the model's sample period %g s is %s; give --period\n",
                    m->name, m->ts, why);
            return -1;
        }
    }
    if (o->channel == NULL)
        o->channel = o->bus->default_channel;
    return 0;
}

/* ------------------------------------------------------------------ run */

typedef struct {
    const rt_model_t *m;
    const rt_options_t *o;
    rt_bus_t bus;
    rt_log_t log;
    rt_hist_t latency, exec;
    /* per rate group: execution time, runs, overruns (the group finished later than its
     * period after the tick's release), the longest response, whether it ran this tick */
    rt_hist_t group_exec[RT_MAX_GROUPS];
    unsigned long group_runs[RT_MAX_GROUPS], group_overruns[RT_MAX_GROUPS];
    long long group_response_max[RT_MAX_GROUPS];
    int ran[RT_MAX_GROUPS];
    double u[MAX_IO], y[MAX_IO];
    rt_frame_t tx[MAX_FRAMES];
    int seen[MAX_FRAMES];
    int n_seen;
    struct timespec t0;
    unsigned long cycle, overruns, skipped, steps;
    unsigned long unknown_ids, own_ids, bad_frame, sat_in, sat_out, calibrations;
    unsigned long wd_trips, wd_recoveries;
    int wd_count, tripped, tripped_at_exit;
    int mlocked, fifo, pinned;
    const char *exit_reason;
    rt_xcp_t xcp; /* the XCP slave: calibration and DAQ (rt_xcp.h) */
} rt_state_t;

static rt_state_t S; /* static: nothing allocated on the stack of the loop */

static unsigned long runtime_bytes(void) { return (unsigned long)sizeof S; }

static long long ts_ns(const struct timespec *t) { return (long long)t->tv_sec * NS_PER_S + t->tv_nsec; }

static long long now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return ts_ns(&t) - ts_ns(&S.t0);
}

static void ns_to_ts(long long ns, struct timespec *t)
{
    ns += ts_ns(&S.t0);
    t->tv_sec = (time_t)(ns / NS_PER_S);
    t->tv_nsec = (long)(ns % NS_PER_S);
}

static void event(const char *text) { rt_log_event(&S.log, now_ns(), S.cycle, text); }

static int xcp_send(void *bus, const rt_frame_t *frame) { return rt_bus_send(bus, frame); }

/* Read the pending frames (at most MAX_RX_PER_CYCLE); returns how many were sensor frames. */
static int receive_all(void)
{
    rt_frame_t f;
    int got = 0, n = 0;
    int rc;
    while (n++ < MAX_RX_PER_CYCLE && (rc = rt_bus_recv(&S.bus, &f)) > 0) {
        int k;
        if (rc != 1)
            continue; /* malformed, counted by the backend */
        if ((k = rt_xcp_owns(&S.xcp, &f)) != 0) {
            if (k == 1) /* a command: handled here, between two control steps */
                rt_xcp_command(&S.xcp, &f, now_ns());
            else
                S.own_ids++;
            continue;
        }
        k = S.m->decode(&f, S.u, &S.sat_in);
        if (k >= 0) {
            got++;
            if (k < MAX_FRAMES && !S.seen[k]) {
                S.seen[k] = 1;
                S.n_seen++;
            }
        } else if (k == RT_RX_OWN) {
            S.own_ids++;
        } else if (k == RT_RX_BAD_FRAME) {
            S.bad_frame++;
        } else if (k == RT_RX_CAL) {
            S.calibrations++;
            event("calibration frame: a tunable parameter was set");
        } else {
            S.unknown_ids++;
        }
    }
    return got;
}

/* Send the command frames: those of the rate groups that ran this cycle (every frame
 * with safe outputs, when the watchdog has tripped). */
static void send_outputs(void)
{
    int i;
    S.m->encode(S.y, S.tx, &S.sat_out);
    for (i = 0; i < S.m->n_tx; i++) {
        int g = S.m->tx_group[i];
        if (S.tripped || g < 0 || S.ran[g])
            rt_bus_send(&S.bus, &S.tx[i]);
    }
}

static void log_cycle(int rx)
{
    const double *groups[2];
    int counts[2];
    groups[0] = S.u;
    groups[1] = S.y;
    counts[0] = S.m->n_inputs;
    counts[1] = S.m->n_outputs;
    rt_log_record(&S.log, now_ns(), S.cycle, S.tripped, rx, groups, counts, 2);
}

static void trip(void)
{
    char text[120];
    S.tripped = 1;
    S.wd_trips++;
    S.m->safe_outputs(S.y);
    snprintf(text, sizeof text, "watchdog: no sensor frames for %d cycles; outputs at their "
             "safe values", S.o->watchdog);
    event(text);
}

static void recover(void)
{
    S.tripped = 0;
    S.wd_recoveries++;
    event("watchdog: sensor frames are back; control resumes");
}

/* One controller step (one tick) with the current inputs: the rate groups due, in
 * rate-monotonic order, each timed; `release` is the tick's instant, from which a group
 * must be done within its own period. */
static void control_step(long long release)
{
    const rt_model_t *m = S.m;
    int g;
    m->step_begin(S.u);
    for (g = 0; g < m->n_groups; g++) {
        long long begin, end;
        S.ran[g] = m->group_due(g);
        if (!S.ran[g])
            continue;
        begin = now_ns();
        m->step_group(g);
        end = now_ns();
        rt_hist_add(&S.group_exec[g], end - begin);
        S.group_runs[g]++;
        if (end - release > S.group_response_max[g])
            S.group_response_max[g] = end - release;
        if ((double)(end - release) > 1e9 * S.o->period * (double)m->groups[g].every)
            S.group_overruns[g]++;
    }
    m->step_end(S.y);
    S.steps++;
}

/* DAQ after the outputs are on the bus: XCP event g is rate group g, so each DAQ list
 * samples at its group's rate; the groups of one tick share one timestamp. */
static void daq_events(void)
{
    int g;
    long long t = now_ns();
    for (g = 0; g < S.m->n_groups; g++)
        if (S.ran[g])
            rt_xcp_event(&S.xcp, (unsigned)g, t);
}

/* No step this cycle: no group ran. */
static void no_step(void) { memset(S.ran, 0, sizeof S.ran); }

/* Touch the stack the loop may use, so that no page fault happens in the loop. */
static void prefault_stack(void)
{
    volatile unsigned char stack[64 * 1024];
    size_t i;
    for (i = 0; i < sizeof stack; i += 1024)
        stack[i] = 0;
}

static void setup_realtime(const rt_options_t *o, const char *name)
{
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
        S.mlocked = 1;
        prefault_stack();
    } else {
        fprintf(stderr, "%s_rt: warning: mlockall: %s; running with pageable memory\n", name,
                strerror(errno));
    }
    if (o->priority > 0) {
        struct sched_param sp;
        int rc;
        memset(&sp, 0, sizeof sp);
        sp.sched_priority = o->priority;
        rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
        if (rc == 0)
            S.fifo = 1;
        else
            fprintf(stderr, "%s_rt: warning: SCHED_FIFO priority %d: %s; running with normal "
                    "scheduling\n", name, o->priority, strerror(rc));
    }
    if (o->cpu >= 0) {
        char err[160];
        if (rt_set_affinity(o->cpu, err, sizeof err) == 0)
            S.pinned = 1;
        else
            fprintf(stderr, "%s_rt: warning: %s; running on any CPU\n", name, err);
    }
}

/* Nanoseconds of a checked time in seconds (0 <= s <= DURATION_MAX_S + PERIOD_MAX_S). */
static long long s_to_ns(double s) { return (long long)llround(s * 1e9); }

/* The last instant the loop may run: the duration, or DURATION_MAX_S without one (so no
 * nanosecond count of the loop can overflow, whatever the run's length). */
static long long stop_ns(void)
{
    return s_to_ns(S.o->duration > 0.0 ? S.o->duration : DURATION_MAX_S);
}

static void run_periodic(void)
{
    long long period = s_to_ns(S.o->period); /* >= 1 us: checked with the options */
    long long next = period, stop_at = stop_ns();
    S.tripped = 1; /* safe outputs until the first sensor frames arrive */
    S.m->safe_outputs(S.y);
    while (!stop_signal && next <= stop_at) {
        struct timespec wake;
        long long woke, end;
        int rc, got;
        ns_to_ts(next, &wake);
        rc = clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &wake, NULL);
        if (rc == EINTR)
            continue; /* a signal: the loop condition decides */
        if (rc != 0) {
            S.exit_reason = "error";
            event("clock_nanosleep failed; stopping");
            return;
        }
        woke = now_ns();
        rt_hist_add(&S.latency, woke - next);
        got = receive_all();
        if (got > 0) {
            S.wd_count = 0;
            if (S.tripped) {
                if (S.wd_trips == 0 && S.steps == 0) { /* first sensor frames */
                    S.tripped = 0;
                    event("sensor frames present; control starts");
                } else {
                    recover();
                }
            }
        } else if (!S.tripped && ++S.wd_count >= S.o->watchdog) {
            trip();
        }
        if (!S.tripped)
            control_step(next);
        else
            no_step();
        send_outputs();
        if (!S.tripped)
            daq_events();
        log_cycle(got);
        S.cycle++;
        end = now_ns();
        rt_hist_add(&S.exec, end - woke);
        next += period;
        if (end > next) {
            S.overruns++;
            if (S.o->overrun == RT_OVERRUN_SKIP) {
                /* every instant already past is skipped: next, next + period, ... <= end,
                 * counted up to the duration; computed, not looped over */
                long long missed = (end - next) / period + 1;
                long long last = end < stop_at ? end : stop_at;
                if (last >= next)
                    S.skipped += (unsigned long)((last - next) / period + 1);
                next += missed * period;
            }
        }
    }
}

static void run_lockstep(void)
{
    /* <= 3600 s * 1e6 cycles = 3.6e18 ns: inside int64 by the option limits */
    long long timeout = s_to_ns(S.o->period) * S.o->watchdog;
    long long last = now_ns(), stop_at = stop_ns();
    S.m->safe_outputs(S.y);
    while (!stop_signal && now_ns() < stop_at) {
        int rc = rt_bus_wait(&S.bus, 100000000L);
        long long t = now_ns();
        if (rc == 1 && receive_all() > 0) {
            last = t;
            if (S.tripped)
                recover();
        } else if (!S.tripped && S.steps > 0 && t - last >= timeout) {
            trip();
            send_outputs();
            log_cycle(0);
        }
        if (S.n_seen == S.m->n_rx && S.m->n_rx > 0) {
            long long begin = now_ns();
            control_step(begin);
            send_outputs();
            daq_events();
            log_cycle(S.m->n_rx);
            S.cycle++;
            memset(S.seen, 0, sizeof S.seen);
            S.n_seen = 0;
            rt_hist_add(&S.exec, now_ns() - begin);
        }
    }
}

static const char *signame(int sig)
{
    return sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "none";
}

static void write_counter(FILE *f, const char *key, unsigned long v, int last)
{
    fprintf(f, "    \"%s\": %lu%s\n", key, v, last ? "" : ",");
}

static int write_stats(const char *path, double elapsed)
{
    FILE *f = fopen(path, "w");
    unsigned long i, guard[RT_GUARD_COUNTERS];
    if (f == NULL) {
        fprintf(stderr, "%s_rt: cannot write statistics '%s': %s\n", S.m->name, path,
                strerror(errno));
        return -1;
    }
    fprintf(f, "{\n  \"model\": \"%s\",\n  \"mode\": \"%s\",\n", S.m->name,
            S.o->lockstep ? "lockstep" : "realtime");
    fprintf(f, "  \"bus\": {\"backend\": \"%s\", \"channel\": \"%s\", \"port\": %d, "
            "\"can_fd\": %s},\n",
            S.o->bus->name, S.o->channel,
            S.o->port, S.bus.can_fd ? "true" : "false");
    fprintf(f, "  \"period_s\": %.9g,\n  \"elapsed_s\": %.6f,\n  \"exit\": {\"reason\": "
            "\"%s\", \"signal\": \"%s\"},\n",
            S.o->period, elapsed, S.exit_reason, signame((int)stop_signal));
    fprintf(f, "  \"cycles\": %lu,\n  \"steps\": %lu,\n  \"overruns\": %lu,\n  "
            "\"skipped_cycles\": %lu,\n  \"overrun_policy\": \"%s\",\n",
            S.cycle, S.steps, S.overruns, S.skipped,
            S.o->overrun == RT_OVERRUN_SKIP ? "skip" : "catch-up");
    fprintf(f, "  \"realtime\": {\"mlockall\": %s, \"sched_fifo\": %s, \"priority\": %d, "
            "\"cpu\": %d, \"pinned\": %s},\n",
            S.mlocked ? "true" : "false", S.fifo ? "true" : "false", S.fifo ? S.o->priority : 0,
            S.o->cpu, S.pinned ? "true" : "false");
    fputs("  \"wake_latency_us\": ", f);
    rt_hist_write_json(&S.latency, f);
    fputs(",\n  \"exec_time_us\": ", f);
    rt_hist_write_json(&S.exec, f);
    fputs(",\n  \"groups\": [", f);
    for (i = 0; i < (unsigned long)S.m->n_groups; i++) {
        const rt_group_t *g = &S.m->groups[i];
        fprintf(f, "%s\n    {\"name\": \"%s\", \"every\": %lu, \"offset\": %lu, "
                "\"period_s\": %.9g, \"runs\": %lu, \"overruns\": %lu, "
                "\"response_max_us\": %.3f, \"exec_time_us\": ",
                i ? "," : "", g->name, g->every, g->offset, S.o->period * (double)g->every,
                S.group_runs[i], S.group_overruns[i], 1e-3 * (double)S.group_response_max[i]);
        rt_hist_write_json(&S.group_exec[i], f);
        fputc('}', f);
    }
    fputs("\n  ],\n  \"frames\": {\n", f);
    write_counter(f, "rx", S.bus.counters.rx_frames, 0);
    write_counter(f, "tx", S.bus.counters.tx_frames, 0);
    write_counter(f, "tx_errors", S.bus.counters.tx_errors, 0);
    write_counter(f, "rx_errors", S.bus.counters.rx_errors, 0);
    write_counter(f, "malformed", S.bus.counters.malformed, 0);
    write_counter(f, "bad_frame", S.bad_frame, 0);
    write_counter(f, "unknown_id", S.unknown_ids, 0);
    write_counter(f, "own_id", S.own_ids, 0);
    write_counter(f, "calibration", S.calibrations, 1);
    fprintf(f, "  },\n  \"xcp\": {\"commands\": %lu, \"errors\": %lu, \"ignored\": %lu, "
            "\"writes\": %lu, \"dtos\": %lu, \"dto_lost\": %lu, \"daq_samples\": [",
            S.xcp.counters.commands, S.xcp.counters.errors, S.xcp.counters.ignored,
            S.xcp.counters.writes, S.xcp.counters.dtos, S.xcp.counters.dto_lost);
    /* per DAQ list, the samples its event took: a master compares what it received */
    for (i = 0; i < S.xcp.n_daq; i++)
        fprintf(f, "%s%lu", i ? ", " : "", S.xcp.daq[i].samples);
    fputs("]},\n", f);
    fputs("  \"saturated\": {\"inputs\": ", f);
    fprintf(f, "%lu, \"outputs\": %lu},\n", S.sat_in, S.sat_out);
    S.m->guard_counts(guard);
    fprintf(f, "  \"guard\": {\"inputs_replaced\": %lu, \"inputs_clamped\": %lu, "
            "\"states_held\": %lu, \"outputs_replaced\": %lu},\n",
            guard[RT_GUARD_INPUTS_REPLACED], guard[RT_GUARD_INPUTS_CLAMPED],
            guard[RT_GUARD_STATES_HELD], guard[RT_GUARD_OUTPUTS_REPLACED]);
    fprintf(f, "  \"watchdog\": {\"cycles\": %d, \"trips\": %lu, \"recoveries\": %lu, "
            "\"tripped_at_exit\": %s},\n",
            S.o->watchdog, S.wd_trips, S.wd_recoveries, S.tripped_at_exit ? "true" : "false");
    fprintf(f, "  \"log\": {\"path\": %s%s%s, \"records\": %lu, \"dropped\": %lu, "
            "\"events_dropped\": %lu},\n",
            S.o->log_path ? "\"" : "", S.o->log_path ? S.o->log_path : "null",
            S.o->log_path ? "\"" : "", S.log.written, S.log.dropped, S.log.ev_dropped);
    fprintf(f, "  \"memory\": {\"model_bytes\": %lu, \"runtime_static_bytes\": %lu},\n",
            (unsigned long)S.m->model_bytes, runtime_bytes());
    fputs("  \"events\": [", f);
    for (i = 0; i < S.log.n_kept; i++) {
        const char *c;
        fprintf(f, "%s\n    {\"t\": %.6f, \"cycle\": %lu, \"text\": \"", i ? "," : "",
                1e-9 * (double)S.log.kept[i].t_ns, S.log.kept[i].cycle);
        for (c = S.log.kept[i].text; *c; c++)
            fputc(*c == '"' || *c == '\\' ? '\'' : *c, f);
        fputs("\"}", f);
    }
    fputs(S.log.n_kept ? "\n  ]\n}\n" : "]\n}\n", f);
    return fclose(f) == 0 ? 0 : -1;
}

int rt_run(const rt_model_t *m, const rt_options_t *o)
{
    struct sigaction sa;
    sigset_t block, unblocked;
    char err[256];
    const char *const *names[2];
    int counts[2], i, rc, status = 0;
    char stats_default[256];
    long long end;

    if (m->n_inputs > MAX_IO || m->n_outputs > MAX_IO || m->n_rx > MAX_FRAMES ||
        m->n_tx > MAX_FRAMES || m->n_groups < 1 || m->n_groups > RT_MAX_GROUPS) {
        fprintf(stderr, "%s_rt: too many signals, frames or rate groups for this runtime\n",
                m->name);
        return 1;
    }
    memset(&S, 0, sizeof S);
    S.m = m;
    S.o = o;
    S.exit_reason = "duration";
    rt_hist_init(&S.latency);
    rt_hist_init(&S.exec);
    for (i = 0; i < m->n_groups; i++)
        rt_hist_init(&S.group_exec[i]);
    for (i = 0; i < m->n_inputs; i++)
        S.u[i] = m->input_start[i];
    clock_gettime(CLOCK_MONOTONIC, &S.t0);

    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0; /* no SA_RESTART: blocking calls return EINTR */
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    if (rt_bus_open(&S.bus, o->bus, o->channel, o->port, o->can_fd, err, sizeof err) != 0) {
        fprintf(stderr, "%s_rt: %s\n", m->name, err);
        return 1;
    }
    if (m->xcp != NULL)
        rt_xcp_init(&S.xcp, m->xcp, S.bus.can_fd, xcp_send, &S.bus);
    {
        unsigned long unused = 0;
        m->safe_outputs(S.y);
        m->encode(S.y, S.tx, &unused);
        for (i = 0; i < m->n_tx; i++) {
            if ((S.tx[i].flags & RT_FRAME_FD) && !S.bus.can_fd) {
                fprintf(stderr, "%s_rt: the DBC sends CAN FD frames (0x%lx, %u bytes) but "
                        "the bus has CAN FD off; drop --no-fd or use a classic-CAN DBC\n",
                        m->name, (unsigned long)S.tx[i].id, (unsigned)S.tx[i].len);
                rt_bus_close(&S.bus);
                return 1;
            }
        }
    }
    names[0] = m->input_names;
    names[1] = m->output_names;
    counts[0] = m->n_inputs;
    counts[1] = m->n_outputs;
    /* the logger thread starts before the loop thread gets SCHED_FIFO: it keeps normal
     * scheduling; it blocks SIGINT/SIGTERM, so they reach the loop thread and interrupt
     * its sleep at once */
    sigemptyset(&block);
    sigaddset(&block, SIGINT);
    sigaddset(&block, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &block, &unblocked);
    rc = rt_log_start(&S.log, o->log_path, 1u << 14, m->n_inputs + m->n_outputs, names, counts,
                      2, m->name);
    pthread_sigmask(SIG_SETMASK, &unblocked, NULL);
    if (rc != 0) {
        fprintf(stderr, "%s_rt: cannot start logging to '%s': %s\n", m->name,
                o->log_path ? o->log_path : "(none)", strerror(errno));
        rt_bus_close(&S.bus);
        return 1;
    }
    m->init();
    setup_realtime(o, m->name);
    fprintf(stderr, "%s_rt: ready (%s on %s, period %g s%s)\n", m->name,
            o->bus->name, o->channel, o->period,
            o->lockstep ? ", lock-step" : "");
    fflush(stderr);

    if (o->lockstep)
        run_lockstep();
    else
        run_periodic();

    if (stop_signal)
        S.exit_reason = "signal";
    else if (strcmp(S.exit_reason, "error") == 0)
        status = 1; /* the clock failed: the run did not last its duration */
    /* shutdown: safe outputs on the bus, controller terminated, logs flushed */
    S.tripped_at_exit = S.tripped;
    m->safe_outputs(S.y);
    send_outputs();
    S.tripped = 1;
    log_cycle(0);
    snprintf(err, sizeof err, "stop (%s): outputs at their safe values",
             stop_signal ? signame((int)stop_signal) : status ? "error" : "duration elapsed");
    event(err);
    m->terminate();
    end = now_ns();
    rt_log_stop(&S.log);
    rt_bus_close(&S.bus);
    if (o->stats_path == NULL) {
        snprintf(stats_default, sizeof stats_default, "%s_stats.json", m->name);
    }
    if (write_stats(o->stats_path ? o->stats_path : stats_default, 1e-9 * (double)end) != 0)
        status = 1;
    return status;
}

int rt_main(const rt_model_t *m, const rt_bus_backend_t *const *backends, int argc,
            char **argv)
{
    rt_options_t o;
    int rc = rt_parse_options(m, backends, argc, argv, &o);
    if (rc != 0)
        return rc > 0 ? 0 : 2;
    return rt_run(m, &o);
}
