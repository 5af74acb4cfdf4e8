/* Compiled SIL loop for model '{{ name }}', written by mbd.sil from the same algorithm as
 * mbd.simulation: plant by RK4 (generated kernels), controller by its generated step
 * function, inputs sampled at the half steps.  Used for fast and batch SIL runs. */
#include <stddef.h>
#include "{{ name }}.h"
#include "{{ name }}_plant_kernels.h"

#define NX {{ nx }}
#define NUC {{ nuc }}
#define NYC {{ nyc }}
#define NUD {{ nud }}
#define NYD {{ nyd }}
#define NZ {{ nz }}
#define NE {{ ne }}
#define NP {{ np }}

/* where each plant / controller input comes from: 0 external, 1 controller, 2 plant */
{% for tbl, rows in tables.items() %}
static const int {{ tbl }}[{{ rows|length if rows else 1 }}] = { {{ rows|join(", ") if rows else "0" }} };
{% endfor %}

static {{ name }}_t mbd_loop_m;

static void gather(const int *kind, const int *idx, int n, const double *ext, const double *yd,
                   const double *yc, double *out) {
    int i;
    for (i = 0; i < n; ++i) {
        out[i] = kind[i] == 0 ? ext[idx[i]] : kind[i] == 1 ? yd[idx[i]] : yc[idx[i]];
    }
}

static void plant_g(const double *x, const double *u, const double *p, double *y) {
    const casadi_real *arg[{{ name }}_plant_g_SZ_ARG];
    casadi_real *res[{{ name }}_plant_g_SZ_RES];
    int iw[{{ name }}_plant_g_SZ_IW + 1];
    casadi_real w[{{ name }}_plant_g_SZ_W + 1];
    arg[0] = x; arg[1] = u; arg[2] = p;
    res[0] = y;
    {{ name }}_plant_g(arg, res, iw, w, 0);
}

static void plant_step(const double *x, const double *u0, const double *um, const double *u1,
                       const double *p, double *xn) {
    const casadi_real *arg[{{ name }}_plant_rk4_SZ_ARG];
    casadi_real *res[{{ name }}_plant_rk4_SZ_RES];
    int iw[{{ name }}_plant_rk4_SZ_IW + 1];
    casadi_real w[{{ name }}_plant_rk4_SZ_W + 1];
    arg[0] = x; arg[1] = u0; arg[2] = um; arg[3] = u1; arg[4] = p;
    res[0] = xn;
    {{ name }}_plant_rk4(arg, res, iw, w, 0);
}

/* The tunable parameters as {{ name }}_init() leaves them, in the order of
 * {{ name }}_param_names: the defaults mbd_sil_loop starts from.  Returns their number,
 * or -1 when there are more than capacity. */
int mbd_sil_loop_defaults(int capacity, double *values) {
    int i;
    if ({{ name | upper }}_N_PARAMS > capacity) return -1;
    {{ name }}_init(&mbd_loop_m);
    for (i = 0; i < {{ name | upper }}_N_PARAMS; ++i) {
        if ({{ name }}_get_param(&mbd_loop_m, i, &values[i]) != 0) return -1;
    }
    return {{ name | upper }}_N_PARAMS;
}

/* Runs n steps of dt (the controller every sub steps).  ext: (2n+1) x NE values at
 * t_k and t_k + dt/2; tun: (index, value) pairs for set_param, the parameters a run
 * overrides (the others keep their defaults from init()).  Records (n+1) rows of
 * x, yc, z, yd.  Returns 0, or k+1 when the state became non-finite at step k. */
int mbd_sil_loop(int n, int sub, const double *ext, const double *x0, const double *p,
                 int ntun, const int *tun_index, const double *tun_value,
                 double *rec_x, double *rec_yc, double *rec_z, double *rec_yd) {
    double x[NX + 1], xn[NX + 1], uc[NUC + 1], um[NUC + 1], u1[NUC + 1], ud[NUD + 1];
    double yc[NYC + 1], yd[NYD + 1], zk[NZ + 1];
    {{ name }}_inputs_t in;
    {{ name }}_outputs_t out;
    int k, i;
    {{ name }}_init(&mbd_loop_m);
    for (i = 0; i < ntun; ++i) {
        if ({{ name }}_set_param(&mbd_loop_m, tun_index[i], tun_value[i]) != 0) return -1;
    }
    for (i = 0; i < NX; ++i) x[i] = x0[i];
    for (i = 0; i < NYC; ++i) yc[i] = 0.0;
    for (i = 0; i < NZ; ++i) zk[i] = mbd_loop_m.z[i];
{% for s in yd_start %}
    yd[{{ loop.index0 }}] = {{ s | c_double }};
{% endfor %}
    for (k = 0; k <= n; ++k) {
        const double *e0 = ext + (size_t)(2 * k) * NE;
        gather(src_c_kind, src_c_idx, NUC, e0, yd, yc, uc);
        plant_g(x, uc, p, yc);
        if (k % sub == 0) {
            gather(src_d_kind, src_d_idx, NUD, e0, yd, yc, ud);
            for (i = 0; i < NZ; ++i) zk[i] = mbd_loop_m.z[i];
{% for s in inputs %}
            in.{{ s }} = ud[{{ loop.index0 }}];
{% endfor %}
            {{ name }}_step(&mbd_loop_m, &in, &out);
{% for s in outputs %}
            yd[{{ loop.index0 }}] = out.{{ s }};
{% endfor %}
        }
        gather(src_c_kind, src_c_idx, NUC, e0, yd, yc, uc);
        plant_g(x, uc, p, yc);
        for (i = 0; i < NX; ++i) rec_x[(size_t)k * NX + i] = x[i];
        for (i = 0; i < NYC; ++i) rec_yc[(size_t)k * NYC + i] = yc[i];
        for (i = 0; i < NZ; ++i) rec_z[(size_t)k * NZ + i] = zk[i];
        for (i = 0; i < NYD; ++i) rec_yd[(size_t)k * NYD + i] = yd[i];
        if (k < n) {
            gather(src_c_kind, src_c_idx, NUC, e0 + NE, yd, yc, um);
            gather(src_c_kind, src_c_idx, NUC, e0 + 2 * NE, yd, yc, u1);
            plant_step(x, uc, um, u1, p, xn);
            for (i = 0; i < NX; ++i) {
                if (!(xn[i] - xn[i] == 0.0)) return k + 1;
                x[i] = xn[i];
            }
        }
    }
    (void)NP;
    return 0;
}

/* The counts of the controller's guard (mbd.guard) in the last run, in the order of
 * {{ name }}_guard_t: inputs replaced, inputs clamped, states held, outputs replaced. */
void mbd_sil_loop_guard(unsigned long *counts) {
    counts[0] = mbd_loop_m.guard.inputs_replaced;
    counts[1] = mbd_loop_m.guard.inputs_clamped;
    counts[2] = mbd_loop_m.guard.states_held;
    counts[3] = mbd_loop_m.guard.outputs_replaced;
}
