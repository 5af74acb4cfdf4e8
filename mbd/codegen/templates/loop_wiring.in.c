{#
  The wiring of a compiled MIL loop: where each plant and controller input comes from
  (the tables of mbd.codegen.compiled_loop.wiring_tables), the gather of those inputs,
  and the call of one generated kernel with its work arrays on the stack.  Imported by
  the closed loop (closed_loop.in.c) and the closed loop with events (event_loop.in.c).
#}
{% macro wiring(tables) %}
/* where each plant / controller input comes from: 0 external, 1 controller, 2 plant */
{% for tbl, rows in tables.items() %}
static const int {{ tbl }}[{{ rows|length if rows else 1 }}] = { {{ rows|join(", ") if rows else "0" }} };
{% endfor %}

static void gather(const int *kind, const int *idx, int n, const double *ext, const double *yd,
                   const double *yc, double *out) {
    int i;
    for (i = 0; i < n; ++i) {
        out[i] = kind[i] == 0 ? ext[idx[i]] : kind[i] == 1 ? yd[idx[i]] : yc[idx[i]];
    }
}

/* One call of generated kernel fn (one output, out) on the inputs that follow, with work
 * arrays on the stack of the sizes its header gives. */
#define CALL_KERNEL(fn, out, ...)                                                            \
    do {                                                                                     \
        const casadi_real *arg_[fn##_SZ_ARG + 1] = {__VA_ARGS__};                            \
        casadi_real *res_[fn##_SZ_RES + 1];                                                  \
        int iw_[fn##_SZ_IW + 1];                                                             \
        casadi_real w_[fn##_SZ_W + 1];                                                       \
        res_[0] = (out);                                                                     \
        fn(arg_, res_, iw_, w_, 0);                                                          \
    } while (0)
{% endmacro %}
