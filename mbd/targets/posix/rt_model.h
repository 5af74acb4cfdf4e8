/* What the runtime needs of one model: the controller behind the generated C API and
 * its bus glue (frame decoding/encoding through the cantools-generated DBC code).
 * The per-model glue file <model>_rt_glue.c defines one rt_model_t. */
#ifndef RT_MODEL_H
#define RT_MODEL_H

#include <stddef.h>

#include "rt_bus.h"
#include "rt_xcp.h"

/* decode() results other than a sensor frame index >= 0 */
#define RT_RX_UNKNOWN (-1)   /* an identifier the DBC does not give the controller */
#define RT_RX_OWN (-2)       /* one of the controller's own output frames */
#define RT_RX_BAD_FRAME (-3)  /* a known identifier whose frame does not unpack (length, RTR) */
#define RT_RX_CAL (-4)       /* a calibration frame: a tunable parameter was set */

/* The counters of the controller's guard, in the order of guard_counts() */
#define RT_GUARD_INPUTS_REPLACED 0  /* non-finite inputs replaced by their fallback */
#define RT_GUARD_INPUTS_CLAMPED 1   /* finite inputs outside their range, clamped */
#define RT_GUARD_STATES_HELD 2      /* steps whose update was not finite: state kept */
#define RT_GUARD_OUTPUTS_REPLACED 3 /* non-finite outputs replaced by their safe value */
#define RT_GUARD_COUNTERS 4

/* The most rate groups a controller may have on this runtime (each has its statistics). */
#define RT_MAX_GROUPS 8

/* One rate group of the controller: due at the ticks where tick mod every == offset
 * (tick: the steps taken since init).  A single-rate controller is one group, every 1. */
typedef struct {
    const char *name;
    unsigned long every;  /* period in base periods (ts) */
    unsigned long offset; /* first tick */
} rt_group_t;

typedef struct {
    const char *name;  /* model name */
    double ts;         /* sample period of the controller [s] */
    int n_inputs, n_outputs;
    const char *const *input_names;
    const char *const *output_names;
    const double *input_start; /* input values before the first sensor frame */
    const double *input_min, *input_max;   /* saturation bounds (NAN: none) */
    const double *output_min, *output_max;
    int n_rx;          /* sensor frames that make one complete input set */
    const uint32_t *rx_ids; /* their identifiers */
    int n_tx;          /* output frames sent every step */
    size_t model_bytes; /* sizeof the controller instance (parameters, states, work) */
    void (*init)(void);
    void (*step)(const double *u, double *y); /* one tick: the sequence below */
    int n_groups;      /* rate groups, 1 .. RT_MAX_GROUPS */
    const rt_group_t *groups; /* rate-monotonic: shortest period first */
    /* One tick step by step, so that each group can be timed: step_begin(u), then
     * step_group(g) for each g that group_due(g), then step_end(y). */
    void (*step_begin)(const double *u);
    int (*group_due)(int group);
    void (*step_group)(int group);
    void (*step_end)(double *y);
    /* per command frame (n_tx): the group whose outputs it carries, sent in the cycles
     * that group ran; -1 for a frame sent every cycle */
    const int *tx_group;
    void (*terminate)(void);
    void (*safe_outputs)(double *y);
    /* Decode a received frame into u (only the signals it carries); finite out-of-range
     * values are saturated to the DBC range and counted in *saturated, non-finite ones are
     * left for the controller's guard.  Returns the sensor frame index, or RT_RX_UNKNOWN /
     * RT_RX_OWN / RT_RX_BAD_FRAME (u untouched). */
    int (*decode)(const rt_frame_t *frame, double *u, unsigned long *saturated);
    /* Encode y into the n_tx output frames, saturating (and counting) out-of-range values. */
    void (*encode)(const double *y, rt_frame_t *frames, unsigned long *saturated);
    int n_params;      /* tunable parameters of the controller */
    const char *const *param_names;
    /* *value = tunable parameter `index` (order of param_names) as the instance holds it:
     * 0, or -1 for a bad index (--info reports them after init()). */
    int (*get_param)(int index, double *value);
    /* The controller's guard (mbd.guard) since init: counts[RT_GUARD_*]. */
    void (*guard_counts)(unsigned long counts[RT_GUARD_COUNTERS]);
    int n_states;
    void (*states)(double *z); /* the controller's discrete state (n_states values) */
    /* The XCP slave's view of the controller (rt_xcp.h): the A2L's memory and events. */
    const rt_xcp_desc_t *xcp;
} rt_model_t;

/* Defined by the per-model glue. */
extern const rt_model_t rt_model;

/* Saturate *v to [lo, hi] (NaN bounds mean none); 1 if it had to be changed.  A NaN value
 * becomes the nearest finite bound, or 0 when there is none. */
int rt_saturate(double *v, double lo, double hi);

#endif
