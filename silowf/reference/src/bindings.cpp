#include <nanobind/nanobind.h>
NB_MODULE(_refstep, m) { m.doc() = "reference step (placeholder)"; }
