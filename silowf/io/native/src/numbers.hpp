// One decimal number of a dump (a row value or a header value) -> float64, correctly rounded.
// Free of Python; shared by the row parser (rows.cpp) and the frame scanner (frames.cpp).
#pragma once

#include <charconv>
#include <cstdint>
#include <system_error>

namespace silowf_io {

inline bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r'; }
inline bool is_digit(char c) { return static_cast<unsigned char>(c - '0') < 10u; }

namespace detail {

// Powers of ten exactly representable in float64.
constexpr double kPow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                               1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

// Appends the digits at p to m (p advanced past them); returns how many.  (Eight bytes at a time, SWAR, was
// measured no faster on the engines' %g values, whose digit runs are short.)
template <bool Checked>
inline int digits(const char*& p, const char* e, std::uint64_t& m) {
  const char* d0 = p;
  while ((!Checked || p < e) && is_digit(*p)) m = m * 10 + static_cast<unsigned>(*p++ - '0');
  return static_cast<int>(p - d0);
}

// Clinger's fast path for the decimal forms engines write (%g / %.Ng: at most 17 significant digits): a
// mantissa m <= 2^53 and a power 10^k with |k| <= 22 are both exact in float64, so m * 10^k (or m / 10^-k)
// is one correctly rounded operation, the value std::from_chars gives.  Leading zeros add nothing to m;
// more than 19 digits in all (m may have wrapped), or a value outside the exact range, returns nullptr and
// std::from_chars decides.  `Checked` = false: the caller guarantees that a byte that is not part of the
// number lies before `e` (a newline), so the loops need no bound test.
template <bool Checked>
inline const char* fast_decimal(const char* p, const char* e, double& out) {
  const bool neg = *p == '-';
  if (*p == '-' || *p == '+') ++p;
  std::uint64_t m = 0;
  int ndig = digits<Checked>(p, e, m);
  int exp10 = 0;
  if ((!Checked || p < e) && *p == '.') {
    ++p;
    exp10 = -digits<Checked>(p, e, m);
    ndig -= exp10;
  }
  if (ndig == 0 || ndig > 19) return nullptr;  // no digits (nan, inf, '.'), or m may have overflowed
  if ((!Checked || p < e) && (*p == 'e' || *p == 'E')) {
    ++p;
    const bool eneg = (!Checked || p < e) && *p == '-';
    if ((!Checked || p < e) && (*p == '-' || *p == '+')) ++p;
    if ((Checked && p >= e) || !is_digit(*p)) return nullptr;
    int ev = 0;
    for (; (!Checked || p < e) && is_digit(*p); ++p) {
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

}  // namespace detail

enum class NumberStatus { ok, bad, out_of_range };

// The number starting at p (p < e, *p not blank): the "C" locale's grammar as std::from_chars reads it, plus
// an optional leading '+'; inf/nan in any case.  Returns the end of the number and sets `out`, or nullptr
// with `status` bad / out_of_range.  Does not check what follows the number.  `at_newline`: *e is a
// newline the caller has found (readable, and no part of a number), so the fast path needs no bound tests.
inline const char* parse_number(const char* p, const char* e, bool at_newline, double& out,
                                NumberStatus& status) {
  const char* next = at_newline ? detail::fast_decimal<false>(p, e, out) : detail::fast_decimal<true>(p, e, out);
  if (next != nullptr) return next;
  const char* t = p;
  if (*t == '+' && t + 1 < e && t[1] != '-') ++t;  // from_chars takes no leading '+'
  auto res = std::from_chars(t, e, out);
  if (res.ec == std::errc::result_out_of_range) {
    status = NumberStatus::out_of_range;
    return nullptr;
  }
  if (res.ec != std::errc()) {
    status = NumberStatus::bad;
    return nullptr;
  }
  return res.ptr;
}

}  // namespace silowf_io
