#include "rows.hpp"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <functional>
#include <thread>
#include <vector>

#include "numbers.hpp"

namespace silowf_io {
namespace {

std::size_t count_newlines(const char* b, const char* e) {
  std::size_t n = 0;
  while (b < e) {
    const void* p = std::memchr(b, '\n', static_cast<std::size_t>(e - b));
    if (!p) break;
    ++n;
    b = static_cast<const char*>(p) + 1;
  }
  return n;
}

// One part of a block: parse lines [b, e) into rows starting at `row0` of the column-major output.
struct Part {
  const char* b;
  const char* e;
  std::size_t first_line;  // of the block
  std::size_t row0;        // first output row reserved for this part
  std::size_t rows = 0;    // rows written
  RowError err;
};

void parse_part(Part& p, int ncol, double* out, std::size_t capacity) {
  p.rows = parse_lines(p.b, p.e, ncol, out + p.row0, capacity, capacity - p.row0, p.err);
  if (p.err.failed) p.err.line += p.first_line;
}

}  // namespace

std::size_t parse_lines(const char* b, const char* e, int ncol, double* out, std::size_t stride,
                        std::size_t max_rows, RowError& err) {
  const char* s = b;
  std::size_t line = 0;
  std::size_t r = 0;
  while (s < e) {
    const char* nl = static_cast<const char*>(std::memchr(s, '\n', static_cast<std::size_t>(e - s)));
    const bool at_newline = nl != nullptr;
    const char* eol = at_newline ? nl : e;
    int k = 0;
    for (;;) {
      while (s < eol && is_blank(*s)) ++s;
      if (s >= eol) break;
      if (k == ncol) {
        err = {true, line, "more than " + std::to_string(ncol) + " values"};
        return 0;
      }
      if (k == 0 && r == max_rows) {
        err = {true, line, "more than " + std::to_string(max_rows) + " rows"};
        return 0;
      }
      double v;
      NumberStatus st = NumberStatus::ok;
      const char* next = parse_number(s, eol, at_newline, v, st);
      if (st == NumberStatus::out_of_range) {
        err = {true, line, "value out of the float64 range"};
        return 0;
      }
      if (next == nullptr || (next < eol && !is_blank(*next))) {
        err = {true, line, "non-numeric value"};
        return 0;
      }
      out[static_cast<std::size_t>(k) * stride + r] = v;
      ++k;
      s = next;
    }
    if (k != 0) {
      if (k != ncol) {
        err = {true, line, "expected " + std::to_string(ncol) + " values, found " + std::to_string(k)};
        return 0;
      }
      ++r;
    }
    s = eol + 1;  // past the newline (or past e: done)
    ++line;
  }
  return r;
}


std::size_t row_capacity(const char* buf, std::size_t len) {
  std::size_t n = count_newlines(buf, buf + len);
  return (len > 0 && buf[len - 1] != '\n') ? n + 1 : n;
}

std::size_t parse_rows(const char* buf, std::size_t len, int ncol, double* out, std::size_t capacity,
                       int threads, RowError& err) {
  const char* end = buf + len;
  int n_parts = std::max(1, threads);
  std::vector<Part> parts;
  const char* b = buf;
  std::size_t line = 0;
  std::size_t row0 = 0;
  for (int i = 0; i < n_parts && b < end; ++i) {
    const char* e = end;
    if (i + 1 < n_parts) {
      const char* cut = buf + len * static_cast<std::size_t>(i + 1) / static_cast<std::size_t>(n_parts);
      if (cut <= b) continue;
      const void* nl = std::memchr(cut, '\n', static_cast<std::size_t>(end - cut));
      e = nl ? static_cast<const char*>(nl) + 1 : end;
    }
    parts.push_back(Part{b, e, line, row0});
    std::size_t nl_in = count_newlines(b, e);
    line += nl_in;
    row0 += nl_in + ((e == end && e > b && e[-1] != '\n') ? 1 : 0);
    b = e;
  }
  // one thread per part (plain threads: OpenMP's idle threads spin-wait, costly on a loaded host)
  std::vector<std::thread> pool;
  for (std::size_t i = 1; i < parts.size(); ++i) pool.emplace_back(parse_part, std::ref(parts[i]), ncol, out, capacity);
  if (!parts.empty()) parse_part(parts[0], ncol, out, capacity);
  for (std::thread& t : pool) t.join();
  std::size_t rows = 0;
  for (Part& p : parts) {
    if (p.err.failed) {
      err = p.err;
      return 0;
    }
    if (p.row0 != rows) {  // blank lines in an earlier part: pack the rows down, column by column
      for (int k = 0; k < ncol; ++k) {
        double* col = out + static_cast<std::size_t>(k) * capacity;
        std::memmove(col + rows, col + p.row0, p.rows * sizeof(double));
      }
    }
    rows += p.rows;
  }
  return rows;
}

}  // namespace silowf_io
