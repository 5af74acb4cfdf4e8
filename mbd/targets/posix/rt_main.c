/* main() of every mbd POSIX target executable: the model and the bus backends come from
 * its glue file. */
#include "rt_runtime.h"

int main(int argc, char **argv) { return rt_main(&rt_model, rt_bus_backends, argc, argv); }
