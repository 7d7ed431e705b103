#include "rows.hpp"

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <vector>

#include <omp.h>

namespace silowf_io {
namespace {

inline bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r'; }
inline bool is_digit(char c) { return static_cast<unsigned>(c - '0') < 10u; }

// Powers of ten exactly representable in float64.
constexpr double kPow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                               1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

// Clinger's fast path for the decimal forms engines write (%g: at most 17 significant digits): a mantissa
// m < 2^53 and a power 10^k with |k| <= 22 are both exact in float64, so m * 10^k (or m / 10^-k) is one
// correctly rounded operation, the value std::from_chars gives.  Returns the end of the number, or nullptr
// when the token is outside the fast path (nan, inf, more digits, a larger exponent): from_chars then.
inline const char* fast_decimal(const char* p, const char* e, double& out) {
  bool neg = false;
  if (p < e && (*p == '-' || *p == '+')) {
    neg = *p == '-';
    ++p;
  }
  std::uint64_t m = 0;
  int digits = 0;  // significant digits in m
  int exp10 = 0;
  bool any = false;
  for (; p < e && is_digit(*p); ++p) {
    any = true;
    if (m == 0 && *p == '0') continue;
    if (++digits > 19) return nullptr;
    m = m * 10 + static_cast<unsigned>(*p - '0');
  }
  if (p < e && *p == '.') {
    for (++p; p < e && is_digit(*p); ++p) {
      any = true;
      --exp10;
      if (m == 0 && *p == '0') continue;
      if (++digits > 19) return nullptr;
      m = m * 10 + static_cast<unsigned>(*p - '0');
    }
  }
  if (!any) return nullptr;
  if (p < e && (*p == 'e' || *p == 'E')) {
    ++p;
    bool eneg = false;
    if (p < e && (*p == '-' || *p == '+')) {
      eneg = *p == '-';
      ++p;
    }
    if (p >= e || !is_digit(*p)) return nullptr;
    int ev = 0;
    for (; p < e && is_digit(*p); ++p) {
      if (ev < 100000) ev = ev * 10 + (*p - '0');
    }
    exp10 += eneg ? -ev : ev;
  }
  if (m > (std::uint64_t{1} << 53)) return nullptr;
  double v = static_cast<double>(m);
  if (m != 0) {
    if (exp10 < -22 || exp10 > 22) return nullptr;
    v = exp10 < 0 ? v / kPow10[-exp10] : v * kPow10[exp10];
  }
  out = neg ? -v : v;
  return p;
}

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
  const char* s = p.b;
  std::size_t line = p.first_line;
  std::size_t r = p.row0;
  while (s < p.e) {
    int k = 0;
    for (;;) {
      while (s < p.e && is_blank(*s)) ++s;
      if (s >= p.e || *s == '\n') break;
      if (k == ncol) {
        p.err = {true, line, "more than " + std::to_string(ncol) + " values"};
        return;
      }
      double v;
      const char* next = fast_decimal(s, p.e, v);
      if (next == nullptr) {
        const char* t = s;
        if (*t == '+' && t + 1 < p.e && t[1] != '-') ++t;  // from_chars takes no leading '+'
        auto res = std::from_chars(t, p.e, v);
        if (res.ec == std::errc::result_out_of_range) {
          p.err = {true, line, "value out of the float64 range"};
          return;
        }
        next = res.ec == std::errc() ? res.ptr : nullptr;
      }
      if (next == nullptr || (next < p.e && !is_blank(*next) && *next != '\n')) {
        p.err = {true, line, "non-numeric value"};
        return;
      }
      out[static_cast<std::size_t>(k) * capacity + r] = v;
      ++k;
      s = next;
    }
    if (k != 0) {
      if (k != ncol) {
        p.err = {true, line, "expected " + std::to_string(ncol) + " values, found " + std::to_string(k)};
        return;
      }
      ++r;
    }
    if (s < p.e) ++s;  // the newline
    ++line;
  }
  p.rows = r - p.row0;
}

}  // namespace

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
  const int np = static_cast<int>(parts.size());
#pragma omp parallel for num_threads(np) schedule(static, 1) if (np > 1)
  for (int i = 0; i < np; ++i) parse_part(parts[static_cast<std::size_t>(i)], ncol, out, capacity);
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
