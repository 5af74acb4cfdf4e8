{#
  The model's own controller in a compiled MIL loop: its F and G as one generated kernel
  ({{ name }}_loop_FG), behind the guard of mbd.guard.  Imported by the closed loop
  (closed_loop.in.c) and the closed loop with events (event_loop.in.c); both keep the
  state z, the held outputs yd and the recorded state zk, with NUD, NYD and NZ defined.
#}
{% import "codegen/templates/guard.in.c" as guard %}
{% macro controller(name, guard_lo, guard_hi, fallback, safe) %}
typedef struct {
{{ guard.counters("    ") }}
} loop_guard_t;

static double z[NZ + 1];
static loop_guard_t mbd_loop_guard_counts;
static const double input_lo[NUD + 1] = { {{ guard_lo|join(", ") if guard_lo else "0.0" }} };
static const double input_hi[NUD + 1] = { {{ guard_hi|join(", ") if guard_hi else "0.0" }} };
static const double input_fallback[NUD + 1] = { {{ fallback|map("c_double")|join(", ") if fallback else "0.0" }} };
static const double output_safe[NYD + 1] = { {{ safe|map("c_double")|join(", ") if safe else "0.0" }} };

{{ guard.input_rule("loop_guard_t") }}

{{ guard.output_rule("loop_guard_t") }}

{{ guard.state_rule() }}

/* One controller sample: zk becomes the state that produces the outputs, yd the outputs. */
static void controller_step(const double *ud, const double *p) {
    int i;
    double u[NUD + 1], y[NYD + 1], zn[NZ + 1];
    for (i = 0; i < NZ; ++i) zk[i] = z[i];
    for (i = 0; i < NUD; ++i) {
        u[i] = guard_input(ud[i], input_lo[i], input_hi[i], input_fallback[i],
                           &mbd_loop_guard_counts);
    }
    {
        const casadi_real *arg[{{ name }}_loop_FG_SZ_ARG + 1];
        casadi_real *res[{{ name }}_loop_FG_SZ_RES + 1];
        int iw[{{ name }}_loop_FG_SZ_IW + 1];
        casadi_real w[{{ name }}_loop_FG_SZ_W + 1];
        arg[0] = z;
        arg[1] = u;
        arg[2] = p;
        res[0] = y;
        res[1] = zn;
        {{ name }}_loop_FG(arg, res, iw, w, 0); /* y = G(z, u, p), zn = F(z, u, p) */
    }
    if (all_finite(zn, NZ)) {
        for (i = 0; i < NZ; ++i) z[i] = zn[i];
    } else {
        mbd_loop_guard_counts.states_held++;
    }
    for (i = 0; i < NYD; ++i) yd[i] = guard_output(y[i], output_safe[i], &mbd_loop_guard_counts);
}

/* Starts the controller at z0, its guard's counts at zero. */
static void controller_start(const double *z0) {
    int i;
    for (i = 0; i < NZ; ++i) zk[i] = z0[i];
    for (i = 0; i < NZ; ++i) z[i] = z0[i];
    mbd_loop_guard_counts.inputs_replaced = 0;
    mbd_loop_guard_counts.inputs_clamped = 0;
    mbd_loop_guard_counts.states_held = 0;
    mbd_loop_guard_counts.outputs_replaced = 0;
}

/* The counts of the controller's guard (mbd.guard) since the start, in the order of
 * mbd.guard.GuardCounts: inputs replaced, inputs clamped, states held, outputs replaced. */
void mbd_loop_guard(unsigned long *counts) {
    counts[0] = mbd_loop_guard_counts.inputs_replaced;
    counts[1] = mbd_loop_guard_counts.inputs_clamped;
    counts[2] = mbd_loop_guard_counts.states_held;
    counts[3] = mbd_loop_guard_counts.outputs_replaced;
}
{%- endmacro %}
