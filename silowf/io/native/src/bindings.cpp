// Thin nanobind layer over the row parser and the frame scanner: owns the output arrays and releases the GIL
// while parsing.
#include <Python.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>

#include "frames.hpp"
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

// The read-only bytes of any buffer (bytes, mmap), held for the call.
class Buffer {
 public:
  explicit Buffer(nb::handle obj) {
    if (PyObject_GetBuffer(obj.ptr(), &view_, PyBUF_SIMPLE) != 0) throw nb::python_error();
  }
  ~Buffer() { PyBuffer_Release(&view_); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  const char* data() const { return static_cast<const char*>(view_.buf); }
  std::size_t size() const { return static_cast<std::size_t>(view_.len); }

 private:
  Py_buffer view_{};
};

// The regular frames from byte `pos` (see frames.hpp): a tuple (stop, columns, units or None, box_cols, steps,
// counts, data_starts, times (None where absent), boxes (flat), data (ncol, rows) float64 with each column
// contiguous).  No frame taken: steps is empty and stop == pos.
nb::tuple scan(nb::handle buffer, std::size_t pos, std::size_t max_bytes, int threads, std::size_t part_bytes) {
  Buffer buf(buffer);
  silowf_io::FrameBatch batch;
  std::unique_ptr<double[]> data;
  std::size_t stride = 0;
  {
    nb::gil_scoped_release release;
    batch = silowf_io::scan_headers(buf.data(), buf.size(), std::min(pos, buf.size()), max_bytes);
    stride = batch.total_rows();
    data.reset(new double[std::max<std::size_t>(1, stride * static_cast<std::size_t>(std::max(batch.ncol, 1)))]);
    if (batch.frames() > 0) silowf_io::parse_batch(buf.data(), batch, data.get(), stride, threads, part_bytes);
  }
  double* out = data.release();
  nb::capsule owner(out, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  const std::size_t nf = batch.frames();
  nb::list times;
  for (std::size_t i = 0; i < nf; ++i) {
    if (batch.has_time[i]) times.append(batch.time[i]); else times.append(nb::none());
  }
  // the rows of the frames taken (a frame dropped by parse_batch leaves unused rows after them)
  std::size_t shape[2] = {static_cast<std::size_t>(batch.ncol), batch.total_rows()};
  std::int64_t strides[2] = {static_cast<std::int64_t>(stride), 1};
  nb::object units = batch.has_units ? nb::object(nb::str(batch.units.c_str())) : nb::none();
  return nb::make_tuple(batch.stop, batch.columns, units, batch.box_cols, batch.step, batch.n, batch.data_start,
                        times, batch.box, nb::ndarray<nb::numpy, double, nb::ndim<2>>(out, 2, shape, owner, strides));
}

}  // namespace

NB_MODULE(_rows, m) {
  m.doc() = "Native parser of the numeric rows of LIGGGHTS/LAMMPS text dumps (silowf.io.dump_rows).";
  m.def("parse", &parse, "data"_a, "ncol"_a, "threads"_a = 1,
        "Rows of `data` (bytes) as a (ncol, rows) float64 array (take .T for rows x columns); ValueError "
        "naming the block's line when a line is not `ncol` numbers.");
  m.def("scan", &scan, "buffer"_a, "pos"_a, "max_bytes"_a, "threads"_a = 1, "part_bytes"_a = 1 << 20,
        "The regular frames of a dump from byte `pos` of `buffer` in one call (silowf.io.dump_batch).");
}
