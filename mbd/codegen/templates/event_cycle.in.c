{#
  The C of the cycle resolution of an event iteration (mbd.event_simulation._Run.
  resolve_cycle), written once and imported by both engines that iterate events in C:
  the compiled event loop (event_loop.in.c) and the hybrid plant FMU
  (codegen/fmu/templates/model.in.c).
#}
{% macro insert_value() %}
/* Adds v to the *n sorted distinct values of vals (a cycle's values of one mode), unless
 * it is one of them already. */
static void insert_value(double *vals, int *n, double v) {
    int at = 0, l;
    while (at < *n && vals[at] < v) ++at;
    if (at < *n && vals[at] == v) return;
    for (l = *n; l > at; --l) vals[l] = vals[l - 1];
    vals[at] = v;
    ++*n;
}
{%- endmacro %}
