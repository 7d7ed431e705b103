// Whitespace-separated decimal rows (the data lines of a LIGGGHTS/LAMMPS text dump) -> float64 columns.
// Free of Python; the nanobind layer (bindings.cpp) owns the buffers and the GIL.
#pragma once

#include <cstddef>
#include <string>

namespace silowf_io {

// Why a block was refused; `line` is the 0-based line of the block on which it happened.
struct RowError {
  bool failed = false;
  std::size_t line = 0;
  std::string what;
};

// Upper bound of the rows of buf[0, len): its newlines, plus one for an unterminated last line.
std::size_t row_capacity(const char* buf, std::size_t len);

// Parse every non-blank line of buf[0, len) as exactly `ncol` numbers (correctly rounded, as std::from_chars:
// the "C" locale's grammar, optional '-' or '+', decimal or exponent form, inf/nan in any case; the short
// decimals engines write take an exact fast path) separated by spaces, tabs or a
// '\r' before the newline; blank lines are skipped.  Values go column-major into out[k * capacity + row]
// (capacity = row_capacity(buf, len)); with `threads` > 1 the block is cut at newlines into that many parts
// parsed in parallel and then packed, so the result is identical for every thread count.  Returns the
// number of rows; on a malformed line returns 0 with `err` naming the line (the earliest one in the block).
std::size_t parse_rows(const char* buf, std::size_t len, int ncol, double* out, std::size_t capacity,
                       int threads, RowError& err);

// One thread's part of parse_rows: the non-blank lines of [b, e) as rows r = 0, 1, ... of out[k * stride + r];
// a line past `max_rows` rows is refused ("more than N rows").  Returns the rows, or 0 with `err` (its line
// 0-based from b).
std::size_t parse_lines(const char* b, const char* e, int ncol, double* out, std::size_t stride,
                        std::size_t max_rows, RowError& err);

}  // namespace silowf_io
