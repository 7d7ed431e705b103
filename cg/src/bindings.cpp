#include <nanobind/nanobind.h>
NB_MODULE(_core, m) { m.doc() = "cg native core (placeholder)"; }
