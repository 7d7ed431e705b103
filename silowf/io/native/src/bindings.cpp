// Thin nanobind layer over the row parser: owns the output array and releases the GIL while parsing.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <cstring>
#include <stdexcept>
#include <string>

#include "rows.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

// (ncol, rows) float64 array, row-major over a (ncol, capacity) allocation: each column contiguous.
nb::ndarray<nb::numpy, double, nb::ndim<2>> parse(nb::bytes data, int ncol, int threads) {
  if (ncol < 1) throw std::invalid_argument("ncol must be >= 1");
  const char* buf = data.c_str();
  const std::size_t len = data.size();
  const std::size_t cap = silowf_io::row_capacity(buf, len);
  double* out = new double[std::max<std::size_t>(1, cap * static_cast<std::size_t>(ncol))];
  nb::capsule owner(out, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  silowf_io::RowError err;
  std::size_t rows;
  {
    nb::gil_scoped_release release;
    rows = silowf_io::parse_rows(buf, len, ncol, out, cap, threads, err);
    if (!err.failed && rows < cap) {  // pack the columns to stride `rows`
      for (int k = 1; k < ncol; ++k) std::memmove(out + k * rows, out + k * cap, rows * sizeof(double));
    }
  }
  if (err.failed) throw std::invalid_argument("line " + std::to_string(err.line + 1) + " of the block: " + err.what);
  std::size_t shape[2] = {static_cast<std::size_t>(ncol), rows};
  return nb::ndarray<nb::numpy, double, nb::ndim<2>>(out, 2, shape, owner);
}

}  // namespace

NB_MODULE(_rows, m) {
  m.doc() = "Native parser of the numeric rows of LIGGGHTS/LAMMPS text dumps (silowf.io.dump_rows).";
  m.def("parse", &parse, "data"_a, "ncol"_a, "threads"_a = 1,
        "Rows of `data` (bytes) as a (ncol, rows) float64 array (take .T for rows x columns); ValueError "
        "naming the block's line when a line is not `ncol` numbers.");
}
