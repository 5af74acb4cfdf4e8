/* The POSIX real-time runtime of an mbd controller: command line, scheduling setup,
 * periodic or lock-step loop, watchdog, clean shutdown and statistics. */
#ifndef RT_RUNTIME_H
#define RT_RUNTIME_H

#include "rt_bus.h"
#include "rt_model.h"

typedef enum { RT_OVERRUN_SKIP, RT_OVERRUN_CATCH_UP } rt_overrun_t;

typedef struct {
    double period;          /* [s]; 0: the model's sample period */
    const rt_bus_backend_t *bus; /* --bus: one of the backends given to rt_parse_options */
    const char *channel;    /* the backend's default when none is given */
    int port;               /* udp_multicast port */
    int can_fd;             /* socketcan: enable CAN FD */
    double duration;        /* [s]; 0: until SIGINT/SIGTERM */
    const char *log_path;   /* CSV signal log; NULL: none */
    int priority;           /* SCHED_FIFO priority; 0: normal scheduling */
    int cpu;                /* CPU to pin to; -1: any */
    int watchdog;           /* cycles without sensor frames before safe outputs */
    rt_overrun_t overrun;
    const char *stats_path; /* statistics JSON */
    int lockstep;           /* one step per complete sensor frame set, no sleeping */
    int info;               /* print model facts as JSON and exit */
} rt_options_t;

/* Parse argv into opt (defaults first; --bus picks one of backends, NULL-terminated, the
 * first by default).  Returns 0 to run, 1 after printing help/info (exit 0), -1 on a bad
 * option (message printed, exit 2). */
int rt_parse_options(const rt_model_t *model, const rt_bus_backend_t *const *backends, int argc,
                     char **argv, rt_options_t *opt);
/* Run until the duration ends or SIGINT/SIGTERM arrives; returns the exit status. */
int rt_run(const rt_model_t *model, const rt_options_t *opt);
/* parse + run: the whole main() */
int rt_main(const rt_model_t *model, const rt_bus_backend_t *const *backends, int argc,
            char **argv);

/* Pin the calling thread to one CPU (rt_affinity.c): 0 ok, -1 with err filled. */
int rt_set_affinity(int cpu, char *err, size_t errlen);

#endif
