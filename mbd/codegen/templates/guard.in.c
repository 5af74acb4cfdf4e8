{#
  The guard of a controller step in C (the rules of mbd.guard), written once and imported
  by every template that steps a controller: the controller API (model.in.c, model.in.h)
  and the controller and closed-loop FMUs (codegen/fmu/templates/model.in.c).  The macros
  take the name of the counters' struct type.
#}
{% macro counters(indent) %}
{{ indent }}unsigned long inputs_replaced;  /* non-finite inputs, replaced by their fallback */
{{ indent }}unsigned long inputs_clamped;   /* finite inputs outside their range, clamped */
{{ indent }}unsigned long states_held;      /* steps whose update was not finite (state kept) */
{{ indent }}unsigned long outputs_replaced; /* non-finite outputs, replaced by their safe value */
{%- endmacro %}
{% macro input_rule(counts) %}
/* Guard rules 1 and 2 (mbd.guard): the value of an input the kernels may use. */
{{ c_prototype("static double guard_input", ["double v", "double lo", "double hi", "double fallback", counts ~ " *g"], "") }}
{
    if (!isfinite(v)) {
        g->inputs_replaced++;
        return fallback;
    }
    if (v < lo || v > hi) {
        g->inputs_clamped++;
        return v < lo ? lo : hi;
    }
    return v;
}
{%- endmacro %}
{% macro output_rule(counts) %}
/* Guard rule 3, outputs: a non-finite output leaves as its safe value. */
{{ c_prototype("static double guard_output", ["double v", "double safe", counts ~ " *g"], "") }}
{
    if (isfinite(v)) {
        return v;
    }
    g->outputs_replaced++;
    return safe;
}
{%- endmacro %}
{% macro state_rule() %}
/* Guard rule 3, state: whether every entry of an update is finite (else it is not taken). */
static int all_finite(const casadi_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}
{%- endmacro %}
