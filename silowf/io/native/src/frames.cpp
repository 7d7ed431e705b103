#include "frames.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#include "numbers.hpp"
#include "rows.hpp"

namespace silowf_io {
namespace {

struct Line {
  const char* b;  // stripped of blanks at both ends
  const char* e;
  const char* next;  // after the newline
};

// The line at p, or false when it has no newline before `end` (a cut-short header: not regular).
bool read_line(const char* p, const char* end, Line& out) {
  if (p >= end) return false;
  const char* nl = static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p)));
  if (nl == nullptr) return false;
  const char* b = p;
  const char* e = nl;
  while (b < e && is_blank(*b)) ++b;
  while (e > b && is_blank(e[-1])) --e;
  out = {b, e, nl + 1};
  return true;
}

bool starts_with(const char* b, const char* e, const char* word) {
  const std::size_t n = std::strlen(word);
  return static_cast<std::size_t>(e - b) >= n && std::memcmp(b, word, n) == 0;
}

// A token of the decimal grammar only ([+-] digits [. digits] [e [+-] digits]): the value Python's float()
// gives it (both correctly rounded).  Anything else (inf, nan, '_') is not regular.
bool decimal_token(const char* b, const char* e, double& out) {
  for (const char* p = b; p < e; ++p) {
    if (!is_digit(*p) && *p != '.' && *p != '-' && *p != '+' && *p != 'e' && *p != 'E') return false;
  }
  NumberStatus st = NumberStatus::ok;
  return b < e && parse_number(b, e, false, out, st) == e;
}

// A decimal integer [+-]digits of at most 18 digits.
bool integer_token(const char* b, const char* e, std::int64_t& out) {
  bool neg = false;
  if (b < e && (*b == '-' || *b == '+')) neg = *b++ == '-';
  if (b == e || e - b > 18) return false;
  std::int64_t v = 0;
  for (; b < e; ++b) {
    if (!is_digit(*b)) return false;
    v = v * 10 + (*b - '0');
  }
  out = neg ? -v : v;
  return true;
}

// Up to 3 blank-separated decimal tokens of a box line; returns their count (0: not regular).
int box_line(const Line& ln, double* v) {
  int k = 0;
  const char* p = ln.b;
  while (p < ln.e) {
    const char* q = p;
    while (q < ln.e && !is_blank(*q)) ++q;
    if (k == 3 || !decimal_token(p, q, v[k])) return 0;
    ++k;
    p = q;
    while (p < ln.e && is_blank(*p)) ++p;
  }
  return k;
}

// The column item's names: printable ASCII separated by spaces/tabs; 0 if anything else.
int count_names(const char* b, const char* e) {
  int n = 0;
  bool in = false;
  for (const char* p = b; p < e; ++p) {
    const unsigned char c = static_cast<unsigned char>(*p);
    if (c == ' ' || c == '\t') {
      in = false;
    } else if (c > ' ' && c < 127) {
      if (!in) ++n;
      in = true;
    } else {
      return 0;
    }
  }
  return n;
}

// Offset of the first line at or after `p` (a line start) that begins with "ITEM:", or `len`.
std::size_t next_item(const char* buf, std::size_t len, std::size_t p) {
  const std::size_t start = p;
  while (p < len) {
    const void* hit = std::memchr(buf + p, 'I', len - p);
    if (hit == nullptr) return len;
    const std::size_t x = static_cast<std::size_t>(static_cast<const char*>(hit) - buf);
    if ((x == start || buf[x - 1] == '\n') && len - x >= 5 && std::memcmp(buf + x, "ITEM:", 5) == 0) return x;
    p = x + 1;
  }
  return len;
}

// A last frame is regular when its last non-blank byte is followed by a newline.
bool ends_with_newline(const char* buf, std::size_t b, std::size_t e) {
  while (e > b && (is_blank(buf[e - 1]) || buf[e - 1] == '\n')) {
    if (buf[e - 1] == '\n') return true;
    --e;
  }
  return e == b;
}

struct Header {
  std::int64_t step = 0, n = 0;
  bool has_step = false, has_n = false, has_time = false, has_units = false;
  double time = std::numeric_limits<double>::quiet_NaN();
  std::string units;
  int box_cols = 0;
  double box[9] = {};
  const char* columns_b = nullptr;
  const char* columns_e = nullptr;
  int ncol = 0;
  std::size_t data_start = 0;
};

// The header of the frame at `pos`; false if it is not regular.
bool read_header(const char* buf, std::size_t len, std::size_t pos, Header& h) {
  const char* end = buf + len;
  const char* p = buf + pos;
  for (;;) {
    Line ln;
    if (!read_line(p, end, ln) || !starts_with(ln.b, ln.e, "ITEM:")) return false;
    const char* item = ln.b + 5;
    while (item < ln.e && is_blank(*item)) ++item;
    const std::size_t item_len = static_cast<std::size_t>(ln.e - item);
    const bool atoms = starts_with(item, ln.e, "ATOMS ") || starts_with(item, ln.e, "ATOMS\t");
    if (atoms || starts_with(item, ln.e, "ENTRIES ") || starts_with(item, ln.e, "ENTRIES\t")) {
      h.ncol = count_names(item + (atoms ? 5 : 7), ln.e);
      if (!h.has_step || !h.has_n || h.ncol == 0) return false;
      h.columns_b = item;
      h.columns_e = ln.e;
      h.data_start = static_cast<std::size_t>(ln.next - buf);
      return true;
    }
    Line val;
    if (!read_line(ln.next, end, val)) return false;
    p = val.next;
    if (item_len == 8 && starts_with(item, ln.e, "TIMESTEP")) {
      if (!integer_token(val.b, val.e, h.step)) return false;
      h.has_step = true;
    } else if (starts_with(item, ln.e, "NUMBER OF")) {
      if (!integer_token(val.b, val.e, h.n) || h.n < 0) return false;
      h.has_n = true;
    } else if (item_len == 4 && starts_with(item, ln.e, "TIME")) {
      if (!decimal_token(val.b, val.e, h.time)) return false;
      h.has_time = true;
    } else if (item_len == 5 && starts_with(item, ln.e, "UNITS")) {
      for (const char* c = val.b; c < val.e; ++c) {
        if (static_cast<unsigned char>(*c) < ' ' || static_cast<unsigned char>(*c) >= 127) return false;
      }
      h.units.assign(val.b, val.e);
      h.has_units = true;
    } else if (starts_with(item, ln.e, "BOX BOUNDS")) {
      int cols = box_line(val, h.box);
      for (int r = 1; r < 3 && cols != 0; ++r) {
        Line row;
        if (!read_line(p, end, row)) return false;
        p = row.next;
        double v[3];
        if (box_line(row, v) != cols) cols = 0;
        std::copy(v, v + cols, h.box + r * cols);
      }
      if (cols < 2) return false;
      h.box_cols = cols;
    } else {
      return false;  // an item the engines' canonical headers do not have
    }
  }
}

}  // namespace

std::size_t FrameBatch::total_rows() const {
  std::size_t t = 0;
  for (std::int64_t v : n) t += static_cast<std::size_t>(v);
  return t;
}

void FrameBatch::truncate(std::size_t k) {
  if (k >= frames()) return;
  stop = header_start[k];
  step.resize(k);
  n.resize(k);
  data_start.resize(k);
  data_end.resize(k);
  time.resize(k);
  has_time.resize(k);
  header_start.resize(k);
  if (box_cols > 0) box.resize(k * 3 * static_cast<std::size_t>(box_cols));
  text_bytes = 0;
  for (std::size_t i = 0; i < k; ++i) text_bytes += data_end[i] - data_start[i];
}

FrameBatch scan_headers(const char* buf, std::size_t len, std::size_t pos, std::size_t max_bytes) {
  FrameBatch b;
  b.stop = pos;
  while (pos < len && (b.frames() == 0 || b.text_bytes < max_bytes)) {
    Header h;
    if (!read_header(buf, len, pos, h)) break;
    const std::size_t data_end = next_item(buf, len, h.data_start);
    if (data_end == len && !ends_with_newline(buf, h.data_start, len)) break;
    // a row takes two bytes at least: a larger NUMBER OF is wrong (and would size the output)
    if (static_cast<std::uint64_t>(h.n) > (data_end - h.data_start) / 2 + 1) break;
    const std::string columns(h.columns_b, h.columns_e);
    if (b.frames() == 0) {
      b.columns = columns;
      b.ncol = h.ncol;
      b.has_units = h.has_units;
      b.units = h.units;
      b.box_cols = h.box_cols;
    } else if (columns != b.columns || h.has_units != b.has_units || h.units != b.units ||
               h.box_cols != b.box_cols) {
      break;
    }
    b.header_start.push_back(pos);
    b.step.push_back(h.step);
    b.n.push_back(h.n);
    b.data_start.push_back(h.data_start);
    b.data_end.push_back(data_end);
    b.time.push_back(h.time);
    b.has_time.push_back(h.has_time ? 1 : 0);
    b.box.insert(b.box.end(), h.box, h.box + 3 * h.box_cols);
    b.text_bytes += data_end - h.data_start;
    pos = data_end;
    b.stop = pos;
  }
  return b;
}

void parse_batch(const char* buf, FrameBatch& batch, double* out, std::size_t stride, int threads,
                 std::size_t part_bytes) {
  const std::size_t nf = batch.frames();
  const int ncol = batch.ncol;
  std::vector<std::size_t> row0(nf + 1, 0);
  for (std::size_t i = 0; i < nf; ++i) row0[i + 1] = row0[i] + static_cast<std::size_t>(batch.n[i]);
  std::vector<std::uint8_t> ok(nf, 0);
  std::vector<std::size_t> small;
  for (std::size_t i = 0; i < nf; ++i) {
    const char* b = buf + batch.data_start[i];
    const std::size_t bytes = batch.data_end[i] - batch.data_start[i];
    const std::size_t want = static_cast<std::size_t>(batch.n[i]);
    if (bytes <= part_bytes || threads <= 1) {
      small.push_back(i);
      continue;
    }
    // a large frame: its own parallel parts, then into its rows of the batch
    const std::size_t cap = row_capacity(b, bytes);
    std::vector<double> tmp(std::max<std::size_t>(1, cap * static_cast<std::size_t>(ncol)));
    RowError err;
    const std::size_t rows = parse_rows(b, bytes, ncol, tmp.data(), cap, threads, err);
    if (err.failed || rows != want) continue;
    for (int k = 0; k < ncol; ++k) {
      std::memcpy(out + static_cast<std::size_t>(k) * stride + row0[i], tmp.data() + static_cast<std::size_t>(k) * cap,
                  rows * sizeof(double));
    }
    ok[i] = 1;
  }
  // the small frames, one at a time to whichever thread is free; plain threads, not OpenMP: its idle
  // threads spin-wait, which on a loaded host costs CPU time and wall time
  std::atomic<std::size_t> next{0};
  auto work = [&]() {
    for (std::size_t j = next++; j < small.size(); j = next++) {
      const std::size_t i = small[j];
      const std::size_t want = static_cast<std::size_t>(batch.n[i]);
      RowError err;
      const std::size_t rows = parse_lines(buf + batch.data_start[i], buf + batch.data_end[i], ncol,
                                           out + row0[i], stride, want, err);
      ok[i] = (!err.failed && rows == want) ? 1 : 0;
    }
  };
  const int helpers = (batch.text_bytes > part_bytes && small.size() > 1) ? std::max(0, threads - 1) : 0;
  std::vector<std::thread> pool;
  for (int t = 0; t < helpers; ++t) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  std::size_t good = 0;
  while (good < nf && ok[good]) ++good;
  batch.truncate(good);
}

}  // namespace silowf_io
