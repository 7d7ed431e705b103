#include "deposit.hpp"
#include "numerics.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>

namespace cg {

int max_threads() { return omp_get_max_threads(); }

static int resolve_threads(int nthreads) { return nthreads > 0 ? nthreads : omp_get_max_threads(); }

// Accumulation target of thread tid on a Cartesian grid: thread 0 adds into out itself, the others into
// zeroed buffers of len entries (summed into out afterwards by reduce_buffers).
static double* thread_buffer(int tid, double* out, std::vector<std::vector<double>>& bufs, size_t len) {
  if (tid == 0) return out;
  bufs[tid].assign(len, 0.0);
  return bufs[tid].data();
}

// Sum the buffers of threads 1.. into out (in thread order, parallel over entries: deterministic).
static void reduce_buffers(std::vector<std::vector<double>>& bufs, double* out, size_t len, int nt) {
  if (nt < 2) return;
  const long L = static_cast<long>(len);
#pragma omp parallel for schedule(static) num_threads(nt)
  for (long e = 0; e < L; ++e) {
    double s = out[e];
    for (int t = 1; t < nt; ++t) s += bufs[t][e];
    out[e] = s;
  }
}

namespace {

// Visiting order of n items by their bins bin[i] in [0, nbins] (nbins: items to skip, last): a stable counting
// sort, so that consecutive items touch neighbouring parts of the accumulation buffers (cache locality), and
// the order, hence the result, is deterministic.
std::vector<long> order_by_bins(const std::vector<size_t>& bin, size_t nbins) {
  const size_t n = bin.size();
  std::vector<size_t> start(nbins + 2, 0);
  for (size_t i = 0; i < n; ++i) ++start[bin[i] + 1];
  for (size_t c = 0; c <= nbins; ++c) start[c + 1] += start[c];
  std::vector<long> order(n);
  for (size_t i = 0; i < n; ++i) order[start[bin[i]]++] = static_cast<long>(i);
  return order;
}

template <class Key>
std::vector<long> bin_order(size_t n, size_t nbins, Key key) {
  std::vector<size_t> bin(n);
  for (size_t i = 0; i < n; ++i) bin[i] = key(i);
  return order_by_bins(bin, nbins);
}

// ceil and floor of v as integers, v clamped to +-1e18 (no libm call in the baseline build, which lacks
// roundsd).
inline long ceil_index(double v) {
  v = std::clamp(v, -1e18, 1e18);
  const long i = static_cast<long>(v);  // truncation towards zero
  return i < v ? i + 1 : i;
}
inline long floor_index(double v) {
  v = std::clamp(v, -1e18, 1e18);
  const long i = static_cast<long>(v);
  return i > v ? i - 1 : i;
}

inline long wrap(long k, long n) {
  if (k >= 0 && k < n) return k;  // the common case: no division
  const long m = k % n;
  return m < 0 ? m + n : m;
}

// Spatial bins of a Cartesian grid for the visiting order of its items: about r_c (at least one cell) per
// axis, coarsened until there are at most max(2^16, 2 n) bins; numbered x-major (z fastest), so that the
// static split of the sorted items gives each thread a slab of x, and the items of one bin (and of the next
// ones) deposit into the same few kB of the buffers.
struct CartBins {
  long cells[3], nb[3];
  size_t count;
  CartBins(const CartGrid& g, const Kernel& k, size_t n) {
    for (int a = 0; a < 3; ++a) cells[a] = std::max(1L, std::min(g.n[a], ceil_index(k.rc / g.h[a])));
    const size_t cap = std::max(size_t(1) << 16, 2 * n);
    for (;;) {
      count = 1;
      for (int a = 0; a < 3; ++a) {
        nb[a] = (g.n[a] + cells[a] - 1) / cells[a];
        count *= size_t(nb[a]);
      }
      if (count <= cap) break;
      for (int a = 0; a < 3; ++a)
        if (nb[a] > 1) cells[a] *= 2;
    }
  }
  // bin of a point (clamped to the grid, wrapped on periodic axes); count for a non-finite point
  size_t operator()(const CartGrid& g, const double* x) const {
    if (!finite3(x)) return count;
    size_t key = 0;
    for (int a = 0; a < 3; ++a) {
      long c = floor_index((x[a] - g.lo[a]) / g.h[a]);
      c = g.periodic[a] ? wrap(c, g.n[a]) : std::clamp(c, 0L, g.n[a] - 1);
      key = key * size_t(nb[a]) + size_t(c / cells[a]);
    }
    return key;
  }
};

// Visiting order of n items at the points x(i) (3 doubles each): keys in parallel, then the counting sort.
template <class Pt>
std::vector<long> cart_order(const CartGrid& g, const Kernel& k, size_t n, Pt x, int nt) {
  const CartBins bins(g, k, n);
  std::vector<size_t> bin(n);
  const long N = static_cast<long>(n);
#pragma omp parallel for schedule(static) num_threads(nt)
  for (long i = 0; i < N; ++i) bin[i] = bins(g, x(i));
  return order_by_bins(bin, bins.count);
}

constexpr long kPrefetch = 8;  // items ahead whose data is prefetched (they are visited out of memory order)

// Offsets d (node - x), d^2, wrapped node indices and (Gaussian kernels) e = exp(-d^2/2w^2) of the nodes of a
// window on one axis: the nodes in [xmin, xmax] (clipped on a non-periodic axis), e by one branch-free exp
// a node (vectorised).
struct AxisCache {
  std::vector<long> idx;
  std::vector<double> d, d2, e;
  std::vector<size_t> off;  // idx times a stride (filled by the density path)
  long cnt = 0;
};

CG_INLINE void axis_fill(AxisCache& A, const CartGrid& g, int ax, double xmin, double xmax, double x,
                         const Kernel& k, bool exps) {
  const double lo = g.lo[ax], h = g.h[ax];
  const long n = g.n[ax];
  long k0 = ceil_index((xmin - lo) / h - 0.5), k1 = floor_index((xmax - lo) / h - 0.5);
  if (!g.periodic[ax]) {
    k0 = std::max(k0, 0L);
    k1 = std::min(k1, n - 1);
  }
  const long cnt = std::max(0L, k1 - k0 + 1);
  A.cnt = cnt;
  if (size_t(cnt) > A.idx.size()) {
    A.idx.resize(cnt);
    A.d.resize(cnt);
    A.d2.resize(cnt);
    A.e.resize(cnt);
  }
  long* idx = A.idx.data();
  double *d = A.d.data(), *d2 = A.d2.data(), *e = A.e.data();
  const bool per = g.periodic[ax];
  for (long c = 0; c < cnt; ++c) idx[c] = per ? wrap(k0 + c, n) : k0 + c;
  const double base = lo + (double(k0) + 0.5) * h - x;
#pragma omp simd
  for (long c = 0; c < cnt; ++c) {
    const double dd = base + double(c) * h;
    d[c] = dd;
    d2[c] = dd * dd;
  }
  if (exps) {
    const double c2 = k.inv2w2;
#pragma omp simd
    for (long c = 0; c < cnt; ++c) e[c] = exp_branchfree(std::max(-d2[c] * c2, -700.0));
  }
}

// Fill the three axis caches for a support spanning [lo[a] - rc, hi[a] + rc] around the reference point x
// (a particle: lo = hi = x; a segment: its bounding box). False if the support misses the grid.
CG_INLINE bool fill_axes(AxisCache ax[3], const CartGrid& g, const Kernel& k, const double* x, const double* lo,
                         const double* hi, bool exps) {
  for (int a = 0; a < 3; ++a) {
    axis_fill(ax[a], g, a, lo[a] - k.rc, hi[a] + k.rc, x[a], k, exps);
    if (ax[a].cnt == 0) return false;
  }
  return true;
}

// Adds one particle's Gaussian kernel (window caches ax) times q to buf (len nodes): every z column of the
// window in full, the nodes outside the cutoff sphere masked to zero weight, and every column of the x-y
// window too (columns outside the cutoff circle add zeros): no data-dependent branch or trip count, which
// would cost more in mispredictions than the extra nodes.  The z window may wrap once (periodic axis): nodes
// [0, m) of the window are iz0 + [0, m), the rest 0, 1, ...  Windows of up to 16 nodes in z go in L = 4, 8,
// 12 or 16 lanes (fully unrolled vector code): the z factors are zero-padded per particle, and the padded lanes
// add exact zeros to the nodes after the window (into the next column's; a particle whose last column would
// reach past the buffer's end takes density_gauss_any instead).  False if it did not deposit.
template <int L, bool Wrapped>
CG_INLINE void density_gauss_cols(const CartGrid& g, AxisCache* ax, double qn, double rc2,
                                  const double* __restrict ez0, const double* __restrict dz0,
                                  const double* __restrict ez1, const double* __restrict dz1, size_t iz0,
                                  double* __restrict buf) {
  const size_t ny = size_t(g.n[1]), nz = size_t(g.n[2]);
  const long cx = ax[0].cnt, cy = ax[1].cnt;
  if (ax[1].off.size() < size_t(cy)) ax[1].off.resize(cy);
  size_t* __restrict yoff = ax[1].off.data();
  for (long b = 0; b < cy; ++b) yoff[b] = size_t(ax[1].idx[b]) * nz;
  const long* __restrict ixs = ax[0].idx.data();
  const double* __restrict dx2s = ax[0].d2.data();
  const double* __restrict exs = ax[0].e.data();
  const double* __restrict dy2s = ax[1].d2.data();
  const double* __restrict eys = ax[1].e.data();
  for (long a = 0; a < cx; ++a) {
    const double dx2 = dx2s[a], sx = qn * exs[a];
    double* __restrict plane = buf + size_t(ixs[a]) * ny * nz;
    for (long b = 0; b < cy; ++b) {
      const double dxy2 = dx2 + dy2s[b];
      const double s0 = sx * eys[b];
      double* __restrict col = plane + yoff[b];
      double* __restrict row = col + iz0;
#pragma omp simd
      for (int c = 0; c < L; ++c) {
        const double w = s0 * ez0[c];
        row[c] += dxy2 + dz0[c] < rc2 ? w : 0.0;
      }
      if constexpr (Wrapped) {
#pragma omp simd
        for (int c = 0; c < L; ++c) {
          const double w = s0 * ez1[c];
          col[c] += dxy2 + dz1[c] < rc2 ? w : 0.0;
        }
      }
    }
  }
}

template <int L>
CG_INLINE bool density_gauss_lanes(const CartGrid& g, const Kernel& k, AxisCache* ax, double q, double* buf,
                                   size_t len) {
  const size_t ny = size_t(g.n[1]), nz = size_t(g.n[2]);
  const long cz = ax[2].cnt;
  const size_t iz0 = size_t(ax[2].idx[0]);
  const long m = std::min(cz, long(nz - iz0));
  const bool wrapped = m < cz;
  long mx = 0, my = 0;  // the last column of the window: all padded lanes inside the buffer?
  for (long a = 0; a < ax[0].cnt; ++a) mx = std::max(mx, ax[0].idx[a]);
  for (long b = 0; b < ax[1].cnt; ++b) my = std::max(my, ax[1].idx[b]);
  const size_t last = (size_t(mx) * ny + size_t(my)) * nz;
  if (last + iz0 + L > len || (wrapped && last + L > len)) return false;
  const double inf = std::numeric_limits<double>::infinity();
  alignas(64) double ez0[L], dz0[L], ez1[L], dz1[L];
  for (int c = 0; c < L; ++c) {
    const bool in0 = c < m, in1 = c + m < cz;
    ez0[c] = in0 ? ax[2].e[c] : 0.0;
    dz0[c] = in0 ? ax[2].d2[c] : inf;
    ez1[c] = in1 ? ax[2].e[c + m] : 0.0;
    dz1[c] = in1 ? ax[2].d2[c + m] : inf;
  }
  const double qn = q * k.norm;
  if (wrapped)
    density_gauss_cols<L, true>(g, ax, qn, k.rc2, ez0, dz0, ez1, dz1, iz0, buf);
  else
    density_gauss_cols<L, false>(g, ax, qn, k.rc2, ez0, dz0, ez1, dz1, iz0, buf);
  return true;
}

// The same for any window (z loops of run-time length).
CG_INLINE void density_gauss_any(const CartGrid& g, const Kernel& k, const AxisCache* ax, double q, double* buf) {
  const size_t ny = size_t(g.n[1]), nz = size_t(g.n[2]);
  const size_t cx = ax[0].cnt, cy = ax[1].cnt, cz = ax[2].cnt;
  const size_t iz0 = size_t(ax[2].idx[0]), m = std::min(cz, nz - iz0);
  const double* dz2 = ax[2].d2.data();
  const double* ez = ax[2].e.data();
  const double rc2 = k.rc2;
  for (size_t a = 0; a < cx; ++a) {
    const double dx2 = ax[0].d2[a];
    if (dx2 >= rc2) continue;
    for (size_t b = 0; b < cy; ++b) {
      const double dxy2 = dx2 + ax[1].d2[b];
      if (dxy2 >= rc2) continue;
      const double s0 = q * k.norm * ax[0].e[a] * ax[1].e[b];
      double* col = buf + (size_t(ax[0].idx[a]) * ny + size_t(ax[1].idx[b])) * nz;
      double* row = col + iz0;
#pragma omp simd
      for (size_t c = 0; c < m; ++c) row[c] += dxy2 + dz2[c] < rc2 ? s0 * ez[c] : 0.0;
#pragma omp simd
      for (size_t c = m; c < cz; ++c) col[c - m] += dxy2 + dz2[c] < rc2 ? s0 * ez[c] : 0.0;  // wrapped part
    }
  }
}

// One particle of the density path (one quantity, Gaussian kernel, z window not wider than the grid).
CG_INLINE void density_item_impl(const CartGrid& g, const Kernel& k, AxisCache* ax, const double* x, double q,
                                 double* buf, size_t len) {
  if (!fill_axes(ax, g, k, x, x, x, true)) return;
  const long cz = ax[2].cnt;
  const bool done = cz <= 4    ? density_gauss_lanes<4>(g, k, ax, q, buf, len)
                    : cz <= 8  ? density_gauss_lanes<8>(g, k, ax, q, buf, len)
                    : cz <= 12 ? density_gauss_lanes<12>(g, k, ax, q, buf, len)
                    : cz <= 16 ? density_gauss_lanes<16>(g, k, ax, q, buf, len)
                               : false;
  if (!done) density_gauss_any(g, k, ax, q, buf);
}
CG_ISA_VARIANTS(void, density_item,
                (const CartGrid& g, const Kernel& k, AxisCache* ax, const double* x, double q, double* buf,
                 size_t len),
                (g, k, ax, x, q, buf, len))

// Adds one particle's kernel times its quantities qi (nq) to buf (nodes, nq) and, with gbuf, the kernel
// gradient times qi to gbuf (nodes, nq, 3).  False if its support misses the grid.
CG_INLINE void point_item_impl(const CartGrid& g, const Kernel& k, AxisCache* ax, const double* x, const double* qi,
                               size_t nq, double* buf, double* gbuf) {
  const bool gauss = k.type != KernelType::Lucy;
  if (!fill_axes(ax, g, k, x, x, x, gauss)) return;
  const size_t ny = size_t(g.n[1]), nz = size_t(g.n[2]);
  const size_t cx = ax[0].cnt, cy = ax[1].cnt;
  const double* dz2 = ax[2].d2.data();
  const double* ez = ax[2].e.data();
  const long* iz = ax[2].idx.data();
  for (size_t a = 0; a < cx; ++a) {
    const double dx2 = ax[0].d2[a];
    if (dx2 >= k.rc2) continue;
    for (size_t b = 0; b < cy; ++b) {
      const double dxy2 = dx2 + ax[1].d2[b];
      if (dxy2 >= k.rc2) continue;
      const double exy = gauss ? k.norm * ax[0].e[a] * ax[1].e[b] : 0.0;
      const size_t base = (size_t(ax[0].idx[a]) * ny + size_t(ax[1].idx[b])) * nz;
      // nodes of this column inside the cutoff sphere: a contiguous range [c0, c1)
      size_t c0 = 0, c1 = ax[2].cnt;
      while (c0 < c1 && dxy2 + dz2[c0] >= k.rc2) ++c0;
      while (c1 > c0 && dxy2 + dz2[c1 - 1] >= k.rc2) --c1;
      for (size_t c = c0; c < c1; ++c) {
        const double d2 = dxy2 + dz2[c];
        double wgt, gf = 0.0;
        if (gauss) {
          const double ev = exy * ez[c];
          wgt = ev - k.norm * k.shift;
          gf = -2.0 * k.inv2w2 * ev;
        } else {
          wgt = k.value(d2);
          if (gbuf) gf = k.grad_factor(d2);
        }
        const size_t node = base + size_t(iz[c]);
        double* o = buf + node * nq;
        for (size_t s = 0; s < nq; ++s) o[s] += wgt * qi[s];
        if (gbuf) {
          const double gx = gf * ax[0].d[a], gy = gf * ax[1].d[b], gz = gf * ax[2].d[c];
          double* go = gbuf + node * nq * 3;
          for (size_t s = 0; s < nq; ++s) {
            go[3 * s + 0] += gx * qi[s];
            go[3 * s + 1] += gy * qi[s];
            go[3 * s + 2] += gz * qi[s];
          }
        }
      }
    }
  }
}
CG_ISA_VARIANTS(void, point_item,
                (const CartGrid& g, const Kernel& k, AxisCache* ax, const double* x, const double* qi, size_t nq,
                 double* buf, double* gbuf),
                (g, k, ax, x, qi, nq, buf, gbuf))

// Centred kinetic tensor of one particle (see deposit_kinetic_cart).
CG_INLINE void kinetic_item_impl(const CartGrid& g, const Kernel& k, AxisCache* ax, const double* x,
                                 const double* vi, double mi, const double* V, double* buf) {
  const bool gauss = k.type != KernelType::Lucy;
  if (!fill_axes(ax, g, k, x, x, x, gauss)) return;
  const size_t ny = size_t(g.n[1]), nz = size_t(g.n[2]);
  for (long a = 0; a < ax[0].cnt; ++a) {
    const double dx2 = ax[0].d2[a];
    if (dx2 >= k.rc2) continue;
    for (long b = 0; b < ax[1].cnt; ++b) {
      const double dxy2 = dx2 + ax[1].d2[b];
      if (dxy2 >= k.rc2) continue;
      const double exy = gauss ? k.norm * ax[0].e[a] * ax[1].e[b] : 0.0;
      const size_t base = (size_t(ax[0].idx[a]) * ny + size_t(ax[1].idx[b])) * nz;
      for (long c = 0; c < ax[2].cnt; ++c) {
        const double d2 = dxy2 + ax[2].d2[c];
        if (d2 >= k.rc2) continue;
        const double wgt = mi * (gauss ? exy * ax[2].e[c] - k.norm * k.shift : k.value(d2));
        const size_t node = base + size_t(ax[2].idx[c]);
        const double* Vn = V + 3 * node;
        const double ux = vi[0] - Vn[0], uy = vi[1] - Vn[1], uz = vi[2] - Vn[2];
        double* o = buf + 6 * node;
        o[0] += wgt * ux * ux;
        o[1] += wgt * uy * uy;
        o[2] += wgt * uz * uz;
        o[3] += wgt * ux * uy;
        o[4] += wgt * ux * uz;
        o[5] += wgt * uy * uz;
      }
    }
  }
}
CG_ISA_VARIANTS(void, kinetic_item,
                (const CartGrid& g, const Kernel& k, AxisCache* ax, const double* x, const double* vi, double mi,
                 const double* V, double* buf),
                (g, k, ax, x, vi, mi, V, buf))

// One segment A -> Bp: out[node, c] += q[c] psi(node) over the nodes of its bounding box + r_c.
CG_INLINE void segment_item_impl(const CartGrid& g, const Kernel& k, AxisCache* ax, const double* A,
                                 const double* Bp, const double* qs, size_t nq, double* buf) {
  const double e[3] = {Bp[0] - A[0], Bp[1] - A[1], Bp[2] - A[2]};
  const double blo[3] = {std::min(A[0], Bp[0]), std::min(A[1], Bp[1]), std::min(A[2], Bp[2])};
  const double bhi[3] = {std::max(A[0], Bp[0]), std::max(A[1], Bp[1]), std::max(A[2], Bp[2])};
  if (!fill_axes(ax, g, k, A, blo, bhi, false)) return;
  const size_t ny = size_t(g.n[1]), nz = size_t(g.n[2]);
  for (long ia = 0; ia < ax[0].cnt; ++ia)
    for (long ib = 0; ib < ax[1].cnt; ++ib) {
      const size_t base = (size_t(ax[0].idx[ia]) * ny + size_t(ax[1].idx[ib])) * nz;
      for (long ic = 0; ic < ax[2].cnt; ++ic) {
        const double p[3] = {ax[0].d[ia], ax[1].d[ib], ax[2].d[ic]};
        const double w = k.psi(p, e);
        if (w == 0.0) continue;
        double* o = buf + (base + size_t(ax[2].idx[ic])) * nq;
        for (size_t c = 0; c < nq; ++c) o[c] += w * qs[c];
      }
    }
}
CG_ISA_VARIANTS(void, segment_item,
                (const CartGrid& g, const Kernel& k, AxisCache* ax, const double* A, const double* Bp,
                 const double* qs, size_t nq, double* buf),
                (g, k, ax, A, Bp, qs, nq, buf))

}  // namespace

void deposit_points_cart(const CartGrid& g, const Kernel& k, size_t n, const double* pos, size_t nq,
                         const double* q, double* out, double* grad, int nthreads) {
  const int nt = resolve_threads(nthreads);
  const size_t nodes = g.nodes();
  std::vector<std::vector<double>> bufs(nt), gbufs(nt);
  const std::vector<long> order = cart_order(g, k, n, [&](long i) { return pos + 3 * i; }, nt);
  const long N = static_cast<long>(n);
  const Isa isa = active_isa();
  const bool density = nq == 1 && !grad && k.type == KernelType::Gaussian;
  const auto dens = density_item_for(isa);
  const auto point = point_item_for(isa);
#pragma omp parallel num_threads(nt)
  {
    const int tid = omp_get_thread_num();
    double* buf = thread_buffer(tid, out, bufs, nodes * nq);
    double* gbuf = grad ? thread_buffer(tid, grad, gbufs, nodes * nq * 3) : nullptr;
    AxisCache ax[3];
#pragma omp for schedule(static)
    for (long o = 0; o < N; ++o) {
      const long i = order[o];
      if (o + kPrefetch < N) {  // the items are visited out of memory order
        __builtin_prefetch(pos + 3 * order[o + kPrefetch]);
        __builtin_prefetch(q + nq * order[o + kPrefetch]);
      }
      const double* x = pos + 3 * i;
      if (!finite3(x)) continue;
      // the density path needs a z window no wider than the grid (it wraps at most once)
      if (density && (!g.periodic[2] || 2.0 * k.rc < double(g.n[2] - 1) * g.h[2]))
        dens(g, k, ax, x, q[i], buf, nodes);
      else
        point(g, k, ax, x, q + nq * i, nq, buf, gbuf);
    }
  }
  reduce_buffers(bufs, out, nodes * nq, nt);
  if (grad) reduce_buffers(gbufs, grad, nodes * nq * 3, nt);
}

void deposit_kinetic_cart(const CartGrid& g, const Kernel& k, size_t n, const double* pos,
                          const double* vel, const double* mass, const double* V, double* out,
                          int nthreads) {
  const int nt = resolve_threads(nthreads);
  const size_t nodes = g.nodes();
  std::vector<std::vector<double>> bufs(nt);
  const std::vector<long> order = cart_order(g, k, n, [&](long i) { return pos + 3 * i; }, nt);
  const long N = static_cast<long>(n);
  const auto item = kinetic_item_for(active_isa());
#pragma omp parallel num_threads(nt)
  {
    const int tid = omp_get_thread_num();
    double* buf = thread_buffer(tid, out, bufs, nodes * 6);
    AxisCache ax[3];
#pragma omp for schedule(static)
    for (long o = 0; o < N; ++o) {
      const long i = order[o];
      if (o + kPrefetch < N) {
        __builtin_prefetch(pos + 3 * order[o + kPrefetch]);
        __builtin_prefetch(vel + 3 * order[o + kPrefetch]);
      }
      const double* x = pos + 3 * i;
      if (!finite3(x)) continue;
      item(g, k, ax, x, vel + 3 * i, mass[i], V, buf);
    }
  }
  reduce_buffers(bufs, out, nodes * 6, nt);
}

void deposit_segments_cart(const CartGrid& g, const Kernel& k, size_t ns, const double* a,
                           const double* b, size_t nq, const double* q, double* out, int nthreads) {
  const int nt = resolve_threads(nthreads);
  const size_t nodes = g.nodes();
  std::vector<std::vector<double>> bufs(nt);
  const std::vector<long> order = cart_order(g, k, ns, [&](long s) { return a + 3 * s; }, nt);
  const long NS = static_cast<long>(ns);
  const auto item = segment_item_for(active_isa());
#pragma omp parallel num_threads(nt)
  {
    const int tid = omp_get_thread_num();
    double* buf = thread_buffer(tid, out, bufs, nodes * nq);
    AxisCache ax[3];
#pragma omp for schedule(static)
    for (long o = 0; o < NS; ++o) {
      const long s = order[o];
      const double* A = a + 3 * s;
      const double* Bp = b + 3 * s;
      if (!(finite3(A) && finite3(Bp))) continue;
      item(g, k, ax, A, Bp, q + nq * s, nq, buf);
    }
  }
  reduce_buffers(bufs, out, nodes * nq, nt);
}

void psi_points(const Kernel& k, const double* a, const double* b, size_t np, const double* x, double* out) {
  const double e[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
  for (size_t i = 0; i < np; ++i) {
    const double p[3] = {x[3 * i] - a[0], x[3 * i + 1] - a[1], x[3 * i + 2] - a[2]};
    out[i] = k.psi(p, e);
  }
}

void unit_gauss_rules(int maxp, std::vector<std::vector<double>>& x, std::vector<std::vector<double>>& w) {
  x.assign(maxp + 1, {});
  w.assign(maxp + 1, {});
  for (int p = 1; p <= maxp; ++p) {
    gauss_legendre(p, x[p], w[p]);
    for (int j = 0; j < p; ++j) {
      x[p][j] = 0.5 * (1.0 + x[p][j]);
      w[p][j] *= 0.5;
    }
  }
}

void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w) {
  if (n < 1) throw std::invalid_argument("Gauss-Legendre order must be >= 1");
  x.assign(n, 0.0);
  w.assign(n, 0.0);
  for (int i = 0; i < (n + 1) / 2; ++i) {
    double z = std::cos(M_PI * (i + 0.75) / (n + 0.5));
    double pp = 0.0;
    for (int it = 0; it < 100; ++it) {
      double p1 = 1.0, p2 = 0.0;
      for (int j = 1; j <= n; ++j) {
        const double p3 = p2;
        p2 = p1;
        p1 = ((2.0 * j - 1.0) * z * p2 - (j - 1.0) * p3) / j;
      }
      pp = n * (z * p1 - p2) / (z * z - 1.0);
      const double z1 = z;
      z = z1 - p1 / pp;
      if (std::fabs(z - z1) < 1e-16) {
        // one more evaluation of the derivative at the converged root
        p1 = 1.0;
        p2 = 0.0;
        for (int j = 1; j <= n; ++j) {
          const double p3 = p2;
          p2 = p1;
          p1 = ((2.0 * j - 1.0) * z * p2 - (j - 1.0) * p3) / j;
        }
        pp = n * (z * p1 - p2) / (z * z - 1.0);
        break;
      }
    }
    x[i] = -z;
    x[n - 1 - i] = z;
    w[i] = w[n - 1 - i] = 2.0 / ((1.0 - z * z) * pp * pp);
  }
}

// ----------------------------------------------------------------------------------------------
// Axisymmetric grid
// ----------------------------------------------------------------------------------------------
namespace {

// Azimuthal rule.  With t = sin(theta/2) = tc u the clipped integral becomes
//   (1/pi) int_0^thc F dtheta = (2 tc/pi) int_0^1 F(u) (1 - tc^2 u^2)^{-1/2} du,
//   cos theta = 1 - 2 tc^2 u^2,  d^2 = A0 + (rc^2 - A0) u^2,
// smooth in u for tc <= 1/2 (singularity at u = 1/tc >= 2): Gauss-Legendre in u, no trigonometry, and for
// the Gaussian kernels separable exps, exp(-d^2/2w^2) = e^{-rc^2 u^2/2w^2} e^{-(1 - u^2) dr^2/2w^2}
// e^{-(1 - u^2) dz^2/2w^2}, the last two tabulated per grain, quadrature point and grid row / column
// (Gaussian recurrences), and the Jacobian (1 - tc^2 u_j^2)^{-1/2} as a polynomial in tc^2 per quadrature
// point (no square root or division per point).  The polynomial is chosen per grid row of a point's window,
// with one length for all quadrature points of the row (no branch per point): the Taylor series in tc^2
// u_j^2, cut where its tail is below 1e-16 at the row's largest tc^2 (far from the axis tc^2 is small: 6-8
// terms at r ~ 5 r_c), or else the Chebyshev interpolant on tc^2 in [0, 1/4] (error < 1e-15; near the
// axis).  Nodes with tc > 1/2 (theta_c > 60 degrees: within ~r_c of the axis) use Gauss-Legendre in theta on
// [0, theta_c].
//
// Vectorisation: a grid row of the window is done in blocks of V consecutive nodes held in one vector
// registers (GCC vector extensions, lowered to whatever width the ISA variant has), through the whole
// pipeline: geometry, the u-rule sum over the quadrature points, the moments and the accumulation of every
// output component (only the moments a component has: a tensor costs 13 multiply-adds a node, not 27).
// Lanes past the row's end are masked to zero weight (they add zeros to the buffer nodes that follow, which
// has kLanes of slack at its end).
constexpr double kTcMax2 = 0.25;
constexpr int kMaxTheta = 256;  // most quadrature points per azimuthal rule
constexpr int kMaxTerms = 18;   // most terms of a Jacobian polynomial
constexpr int kBlocks = 2;  // blocks of a row done together (rz_row)
constexpr int kLanes = 8 * kBlocks;  // most lanes of a step (slack of the buffers and tables)

// A block of V nodes, one vector register of the ISA variant: V = 8 (AVX-512), 4 (AVX2), 2 (baseline SSE2)
// (helpers take vectors by reference: no vector values cross a call boundary of the baseline ABI).
template <int V>
struct Lanes {
  static_assert(V * kBlocks <= kLanes, "at most kLanes lanes a step");
  typedef double vd __attribute__((vector_size(V * sizeof(double))));
};
template <class vd>
CG_INLINE void vload(vd& v, const double* p) { std::memcpy(&v, p, sizeof v); }
template <class vd>
CG_INLINE void vstore(double* p, const vd& v) { std::memcpy(p, &v, sizeof v); }
template <class vd>
CG_INLINE void vsqrt(vd& x) {
  for (int i = 0; i < int(sizeof(vd) / sizeof(double)); ++i) x[i] = std::sqrt(x[i]);
}

// Monomial coefficients b[n] in s = tc2 - 1/8 of the Chebyshev interpolant of (1 - tc2 u2)^{-1/2} on
// tc2 in [0, 1/4], and their number: the interpolant at 32 Chebyshev points in sigma = 8 s is truncated
// where the coefficients left out sum to < 1e-15 (the function is analytic with its singularity at
// tc2 = 1/u2 >= 4, so they decay like rho^-k, rho = d + sqrt(d^2 - 1), d = 8/u2 - 1 >= 7, and the tail after
// c_n is about |c_n| rho/(rho - 1): 13 terms for u2 = 1, 5 for u2 = 0.01).
int jacobian_series(double u2, double* b) {
  constexpr int M = 32;
  double c[M];
  for (int k = 0; k < M; ++k) {
    double sum = 0.0;
    for (int m = 0; m < M; ++m) {
      const double th = M_PI * (m + 0.5) / M;
      sum += std::cos(k * th) / std::sqrt(1.0 - (std::cos(th) / 8.0 + 0.125) * u2);
    }
    c[k] = (k == 0 ? 1.0 : 2.0) * sum / M;
  }
  const double d = 8.0 / u2 - 1.0, rho = d + std::sqrt(d * d - 1.0);
  int n = 1;
  while (n < kMaxTerms && std::fabs(c[n]) * rho / (rho - 1.0) >= 1e-15) ++n;
  // sum_k c_k T_k(sigma) -> monomials a in sigma (T_0 = 1, T_1 = sigma, T_{k+1} = 2 sigma T_k - T_{k-1})
  double a[kMaxTerms] = {}, T[kMaxTerms] = {1.0}, Tprev[kMaxTerms] = {};
  for (int k = 0; k < n; ++k) {
    double next[kMaxTerms] = {};
    for (int q = 0; q < kMaxTerms; ++q) {
      a[q] += c[k] * T[q];
      next[q] = (q > 0 ? (k == 0 ? 1.0 : 2.0) * T[q - 1] : 0.0) - (k == 0 ? 0.0 : Tprev[q]);
    }
    std::copy(T, T + kMaxTerms, Tprev);
    std::copy(next, next + kMaxTerms, T);
  }
  for (int q = 0; q < n; ++q) b[q] = a[q] * std::pow(8.0, q);  // in s = sigma/8
  return n;
}

// One output component of a point deposit: out += a M0 + b M1 + c M2, with the angular moments of the
// node M0 = <phi>, M1 = <phi cos>, M2 = <phi cos^2> (cos of the azimuth relative to the point).
struct RZCoef {
  double a, b, c;
};

// The Taylor series sum_n a_n x^n of (1 - x)^{-1/2}, a_n = binom(2n, n)/4^n, cut after N terms (n < N) has a
// truncation error below 1e-16 (relative) for x <= x_N, the largest x with a_N x^N <= 1e-16 (1 - x) (the tail
// is below a_N x^N/(1 - x): a_n decreases).  thr[N] = x_N, N = 1..kMaxTerms (by bisection; thr[0] = -1).
inline void taylor_thresholds(double* thr) {
  thr[0] = -1.0;
  double a = 1.0;
  for (int N = 1; N <= kMaxTerms; ++N) {
    a *= (2.0 * N - 1.0) / (2.0 * N);
    double lo = 0.0, hi = 1.0;
    for (int it = 0; it < 200; ++it) {
      const double mid = 0.5 * (lo + hi);
      (a * std::pow(mid, N) <= 1e-16 * (1.0 - mid) ? lo : hi) = mid;
    }
    thr[N] = lo;
  }
}

struct RZContext {
  const RZGrid& g;
  const Kernel& k;
  size_t ns, nv, nt;
  int nth;
  std::vector<double> gx, gw;  // Gauss-Legendre on [-1, 1] (theta rule)
  // u rule on [0, 1]: u^2, u^4, weight factor uwc (Gaussians: norm uw e^{-rc^2 u^2/2w^2}; Lucy: uw), shift
  // term norm uw shift, the exponent factor cz = (1 - u^2)/2w^2 of the per-axis Gaussian tables and its
  // recurrence factors e^{-2 h^2 cz} for h = dr, dz; Jacobian polynomials (nth, kMaxTerms, zero padded):
  // Chebyshev in tc^2 - 1/8 (jac, ncheb terms for all points) and Taylor in tc^2 (tay: a_n u^2n)
  std::vector<double> u2, u4, uwc, uwc2, uwc4, ush, cz, qqr, qqz, jac, tay;
  std::vector<int> njac;
  int ncheb = 1;
  double u2max = 0.0;
  double taylor_thr[kMaxTerms + 1];  // Taylor polynomials: N terms suffice for tc^2 u^2 <= taylor_thr[N]
  // output components by the moments they take: a M0 (A), b M1 (B), a M0 + c M2 (AC)
  std::vector<int> compA, compB, compAC;

  RZContext(const RZGrid& grid, const Kernel& kern, size_t ns_, size_t nv_, size_t nt_, int ntheta)
      : g(grid), k(kern), ns(ns_), nv(nv_), nt(nt_), nth(ntheta) {
    if (ntheta < 1 || ntheta > kMaxTheta) throw std::invalid_argument("ntheta must be in 1..256");
    gauss_legendre(ntheta, gx, gw);
    const bool gauss = k.type != KernelType::Lucy;
    jac.assign(size_t(nth) * kMaxTerms, 0.0);
    for (int j = 0; j < nth; ++j) {
      const double u = 0.5 * (1.0 + gx[j]), uw = 0.5 * gw[j];
      u2.push_back(u * u);
      u4.push_back(u * u * u * u);
      uwc.push_back(gauss ? k.norm * uw * std::exp(-k.rc2 * k.inv2w2 * u * u) : uw);
      ush.push_back(gauss ? k.norm * uw * k.shift : 0.0);
      cz.push_back((1.0 - u * u) * k.inv2w2);
      qqr.push_back(std::exp(-2.0 * g.dr * g.dr * cz.back()));
      qqz.push_back(std::exp(-2.0 * g.dz * g.dz * cz.back()));
      njac.push_back(jacobian_series(u * u, jac.data() + size_t(j) * kMaxTerms));
      ncheb = std::max(ncheb, njac.back());
      uwc2.push_back(uwc.back() * u2.back());
      uwc4.push_back(uwc.back() * u4.back());
      u2max = std::max(u2max, u * u);
    }
    taylor_thresholds(taylor_thr);
    tay.assign(size_t(nth) * kMaxTerms, 0.0);
    for (int j = 0; j < nth; ++j) {
      double a = 1.0, p = 1.0;
      for (int n = 0; n < kMaxTerms; ++n) {
        tay[size_t(j) * kMaxTerms + n] = a * p;
        a *= (2.0 * n + 1.0) / (2.0 * n + 2.0);
        p *= u2[j];
      }
    }
    int c = 0;
    for (size_t s = 0; s < ns; ++s) compA.push_back(c++);
    for (size_t v = 0; v < nv; ++v) {
      compB.push_back(c++);
      compB.push_back(c++);
      compA.push_back(c++);
    }
    for (size_t t = 0; t < nt; ++t)  // rr, r theta, r z, theta r, theta theta, theta z, z r, z theta, z z
      for (int q = 0; q < 9; ++q) {
        if (q == 8)
          compA.push_back(c++);
        else if (q == 2 || q == 5 || q == 6 || q == 7)
          compB.push_back(c++);
        else
          compAC.push_back(c++);
      }
  }
  size_t ncomp() const { return ns + 3 * nv + 9 * nt; }
};

struct RZWork {
  double* buf;               // component-major accumulation buffer (ncomp, nodes)
  std::vector<RZCoef> coef;  // output components of the point being deposited
  std::vector<double> er, er2, er4;  // u-rule row factors uwc e_j(r), times u^2, u^4 (rows, nth; Gaussians)
  std::vector<double> ez;    // Gaussian table of the window columns (nth, columns + kLanes), zero padded
};

// Output coefficients of a point at azimuth (cos, sin) = (ca, sa): scalars sc (ns), Cartesian vectors vec
// (nv x 3) and tensors ten (nt x 9, row-major), rotated into the point's local (r, theta, z) frame, times
// scale.  Vectors: (M1 v_r, M1 v_theta, M0 v_z); tensors with <sin^2> = M0 - M2.  (The zero coefficients are
// those RZContext's component lists leave out.)
CG_INLINE void rz_coefficients(const RZContext& C, double ca, double sa, const double* sc, const double* vec,
                     const double* ten, double scale, RZCoef* o) {
  for (size_t c = 0; c < C.ns; ++c) *o++ = {scale * sc[c], 0.0, 0.0};
  for (size_t c = 0; c < C.nv; ++c) {
    const double* v = vec + 3 * c;
    *o++ = {0.0, scale * (ca * v[0] + sa * v[1]), 0.0};
    *o++ = {0.0, scale * (-sa * v[0] + ca * v[1]), 0.0};
    *o++ = {scale * v[2], 0.0, 0.0};
  }
  for (size_t c = 0; c < C.nt; ++c) {
    const double* T = ten + 9 * c;
    // L = R T R^T, R = [[ca, sa, 0], [-sa, ca, 0], [0, 0, 1]]: rows of R T, then columns
    double RT[9];
    for (int q = 0; q < 3; ++q) {
      RT[q] = ca * T[q] + sa * T[3 + q];
      RT[3 + q] = -sa * T[q] + ca * T[3 + q];
      RT[6 + q] = T[6 + q];
    }
    double L[9];
    for (int p = 0; p < 3; ++p) {
      L[3 * p + 0] = scale * (ca * RT[3 * p] + sa * RT[3 * p + 1]);
      L[3 * p + 1] = scale * (-sa * RT[3 * p] + ca * RT[3 * p + 1]);
      L[3 * p + 2] = scale * RT[3 * p + 2];
    }
    *o++ = {L[4], 0.0, L[0] - L[4]};   // rr = M2 T_rr + S2 T_tt
    *o++ = {-L[3], 0.0, L[1] + L[3]};  // r theta = M2 T_rt - S2 T_tr
    *o++ = {0.0, L[2], 0.0};           // r z
    *o++ = {-L[1], 0.0, L[3] + L[1]};  // theta r = M2 T_tr - S2 T_rt
    *o++ = {L[0], 0.0, L[4] - L[0]};   // theta theta = S2 T_rr + M2 T_tt
    *o++ = {0.0, L[5], 0.0};           // theta z
    *o++ = {0.0, L[6], 0.0};           // z r
    *o++ = {0.0, L[7], 0.0};           // z theta
    *o++ = {L[8], 0.0, 0.0};           // z z
  }
}

// Node indices [i0, i1] of an axis with nodes lo + (i + 1/2) h, i = 0..n-1, within [x - ext, x + ext].
CG_INLINE bool node_range(double x, double ext, double lo, double h, long n, long& i0, long& i1) {
  i0 = std::max(0L, ceil_index((x - ext - lo) / h - 0.5));
  i1 = std::min(n - 1, floor_index((x + ext - lo) / h - 0.5));
  return i0 <= i1;
}

// v[j stride + i] = exp(-(x0 + i h)^2 c[j]), i < n, j < nc, with qq[j] = exp(-2 h^2 c[j]): the Gaussian
// recurrence of gauss_row for nc exponent factors at once (vectorised over j).
CG_INLINE void gauss_table(double x0, double h, const double* c, const double* qq, int nc, long n, double* v,
                 long stride) {
  double e[kMaxTheta], q[kMaxTheta];
#pragma omp simd
  for (int j = 0; j < nc; ++j) {
    e[j] = exp_branchfree(-x0 * x0 * c[j]);
    q[j] = exp_branchfree(-(2.0 * x0 * h + h * h) * c[j]);
  }
  for (long i = 0; i < n; ++i) {
#pragma omp simd
    for (int j = 0; j < nc; ++j) {
      v[j * stride + i] = e[j];
      e[j] *= q[j];
      q[j] *= qq[j];
    }
  }
}

// The row tables of a point's window, row-major (contiguous in j): v0[i nc + j] = w0[j] e_j(i), v2 (w2), v4 (w4),
// e_j(i) = exp(-(x0 + i h)^2 c[j]) by the same recurrence.
CG_INLINE void gauss_rows(double x0, double h, const double* c, const double* qq, const double* w0, const double* w2,
                          const double* w4, int nc, long n, double* __restrict v0, double* __restrict v2,
                          double* __restrict v4) {
  double e[kMaxTheta], q[kMaxTheta];
#pragma omp simd
  for (int j = 0; j < nc; ++j) {
    e[j] = exp_branchfree(-x0 * x0 * c[j]);
    q[j] = exp_branchfree(-(2.0 * x0 * h + h * h) * c[j]);
  }
  for (long i = 0; i < n; ++i) {
#pragma omp simd
    for (int j = 0; j < nc; ++j) {
      v0[i * nc + j] = w0[j] * e[j];
      v2[i * nc + j] = w2[j] * e[j];
      v4[i * nc + j] = w4[j] * e[j];
      e[j] *= q[j];
      q[j] *= qq[j];
    }
  }
}

// Lucy kernel values v at squared distances d2 (lanes).
template <class vd>
CG_INLINE void lucy_values(const Kernel& k, const vd& d2, vd& v) {
  vd q = d2 < 0.0 ? 0.0 * d2 : d2;
  vsqrt(q);
  q /= k.rc;
  const vd m = 1.0 - q;
  v = k.norm * (1.0 + 3.0 * q) * m * m * m;
  v = d2 < k.rc2 ? v : 0.0 * v;
}

// Moments at one node by Gauss-Legendre in theta on [0, theta_c] (nodes near the axis).
void theta_rule(const RZContext& C, double A0, double two_rri, double& M0, double& M1, double& M2) {
  double thc = M_PI;
  if (two_rri > 0.0) {
    const double kap = 1.0 - (C.k.rc2 - A0) / two_rri;
    if (kap > -1.0) thc = std::acos(kap);
  }
  const double half = 0.5 * thc;
  double s0 = 0.0, s1 = 0.0, s2 = 0.0;
  for (int j = 0; j < C.nth; ++j) {
    const double ct = std::cos(half * (1.0 + C.gx[j]));
    const double f = C.gw[j] * C.k.value(A0 + two_rri * (1.0 - ct));
    s0 += f;
    s1 += f * ct;
    s2 += f * ct * ct;
  }
  const double fac = half / M_PI;  // (1/pi) int_0^thc = (1/pi)(thc/2) sum w_j f_j
  M0 = fac * s0;
  M1 = fac * s1;
  M2 = fac * s2;
}

// One grid row of a point's window: nodes la + [0, n) of row kk, (r_k - r_i)^2, 2 r_k r_i; z offset dz0 of
// node la; kernel column factors z (nth rows of stride zs, starting at node la), u-rule row factors rowf (and
// rowf u^2, rowf u^4); the Jacobian polynomials poly (nth, kMaxTerms) in tc^2 - off.
struct RZRowJob {
  long la, n;
  double dr2, two_rri, dz0;
  const double* z;
  long zs;
  const double *rowf, *rowf2, *rowf4;
  const double* poly;
  double off;
  double* out;  // buffer at node (kk, la) of component 0
};

// Deposits a row in steps of U blocks of V nodes (lanes past the row masked): geometry, u-rule moments with
// N-term Jacobian polynomials (Horner; Kind 0: Gaussian, 1: shifted Gaussian, 2: Lucy), theta rule for the
// nodes with theta_c > 60 degrees, accumulation of all components.  The U blocks of a step share every
// broadcast coefficient and give U independent Horner chains (the arithmetic of a lane does not depend on U).
template <int V, int N, int Kind>
CG_INLINE void rz_row(const RZContext& C, const RZRowJob& R, const RZCoef* coef, size_t stride) {
  typedef typename Lanes<V>::vd vd;
  constexpr int U = kBlocks;
  const Kernel& k = C.k;
  // some node of the row has theta_c > 60 degrees (tc2 > 1/4 at the smallest A0 = dr2)
  const bool theta = k.rc2 - R.dr2 > kTcMax2 * 2.0 * R.two_rri;
  const double inv = R.two_rri > 0.0 ? 1.0 / (2.0 * R.two_rri) : 0.0;
  const int nth = C.nth;
  const long n = R.n, zs = R.zs;
  const double dz = C.g.dz, dz0 = R.dz0, dr2 = R.dr2, rc2 = k.rc2, off = R.off, two_rri = R.two_rri;
  const double* __restrict poly = R.poly;
  const double* __restrict ztab = R.z;
  const double* __restrict rowf = R.rowf;
  const double* __restrict rowf2 = R.rowf2;
  const double* __restrict rowf4 = R.rowf4;
  const double* __restrict ush = C.ush.data();
  const double* __restrict u2 = C.u2.data();
  const double* __restrict u4 = C.u4.data();
  const double* __restrict uwc = C.uwc.data();
  const vd zero = {};
  vd iota = zero;
  for (int i = 0; i < V; ++i) iota[i] = double(i);
  for (long l0 = 0; l0 < n; l0 += U * V) {
    vd A0[U], span[U], tc2[U], t[U], x[U], s0[U], s1[U], s2[U];
#pragma GCC unroll 4
    for (int b = 0; b < U; ++b) {
      const vd idx = iota + double(l0 + b * V);
      const vd dzv = dz0 + idx * dz;
      A0[b] = dr2 + dzv * dzv;
      span[b] = idx < double(n) ? rc2 - A0[b] : zero - 1.0;  // rc^2 - A0; lanes past the row: outside
      // sin^2(theta_c/2) (2 for a point on the axis; 0 outside the cutoff)
      tc2[b] = span[b] > 0.0 ? (two_rri > 0.0 ? span[b] * inv : zero + 2.0) : zero;
      t[b] = tc2[b] > kTcMax2 ? zero + kTcMax2 : tc2[b];
      x[b] = t[b] - off;
      s0[b] = s1[b] = s2[b] = zero;
    }
    for (int j = 0; j < nth; ++j) {
      const double* __restrict c = poly + size_t(j) * kMaxTerms;
      vd J[U];
#pragma GCC unroll 4
      for (int b = 0; b < U; ++b) J[b] = zero + c[N - 1];
#pragma GCC unroll 18
      for (int m = N - 2; m >= 0; --m) {
        const double cm = c[m];
#pragma GCC unroll 4
        for (int b = 0; b < U; ++b) J[b] = J[b] * x[b] + cm;
      }
#pragma GCC unroll 4
      for (int b = 0; b < U; ++b) {
        if constexpr (Kind == 0) {
          vd z;
          vload(z, ztab + j * zs + l0 + b * V);
          const vd zJ = z * J[b];
          s0[b] += rowf[j] * zJ;
          s1[b] += rowf2[j] * zJ;
          s2[b] += rowf4[j] * zJ;
        } else {
          vd G;
          if constexpr (Kind == 1) {
            vload(G, ztab + j * zs + l0 + b * V);
            G = rowf[j] * G - ush[j];
          } else {
            lucy_values(k, A0[b] + span[b] * u2[j], G);
            G *= uwc[j];
          }
          const vd f = G * J[b];
          s0[b] += f;
          s1[b] += f * u2[j];
          s2[b] += f * u4[j];
        }
      }
    }
#pragma GCC unroll 4
    for (int b = 0; b < U; ++b) {
      if (l0 + b * V >= n) break;  // nothing of the row in this block
      vd fac = t[b];
      vsqrt(fac);
      fac *= 2.0 / M_PI;
      vd M0 = fac * s0[b], M1 = fac * (s0[b] - 2.0 * t[b] * s1[b]),
         M2 = fac * (s0[b] - 4.0 * t[b] * s1[b] + 4.0 * t[b] * t[b] * s2[b]);
      if (theta)
        for (int i = 0; i < V; ++i)
          if (tc2[b][i] > kTcMax2) {
            double ma = 0.0, mb = 0.0, mc = 0.0;
            theta_rule(C, A0[b][i], two_rri, ma, mb, mc);
            M0[i] = ma;
            M1[i] = mb;
            M2[i] = mc;
          }
      const long lb = l0 + b * V;
      for (int c : C.compA) {
        double* o = R.out + c * stride + lb;
        vd v;
        vload(v, o);
        vstore(o, v + coef[c].a * M0);
      }
      for (int c : C.compB) {
        double* o = R.out + c * stride + lb;
        vd v;
        vload(v, o);
        vstore(o, v + coef[c].b * M1);
      }
      for (int c : C.compAC) {
        double* o = R.out + c * stride + lb;
        vd v;
        vload(v, o);
        vstore(o, v + coef[c].a * M0 + coef[c].c * M2);
      }
    }
  }
}

template <int V, int Kind>
CG_INLINE void rz_row_terms(int N, const RZContext& C, const RZRowJob& R, const RZCoef* coef, size_t stride) {
  switch (N) {  // N even, <= kMaxTerms
    case 2: return rz_row<V, 2, Kind>(C, R, coef, stride);
    case 4: return rz_row<V, 4, Kind>(C, R, coef, stride);
    case 6: return rz_row<V, 6, Kind>(C, R, coef, stride);
    case 8: return rz_row<V, 8, Kind>(C, R, coef, stride);
    case 10: return rz_row<V, 10, Kind>(C, R, coef, stride);
    case 12: return rz_row<V, 12, Kind>(C, R, coef, stride);
    case 14: return rz_row<V, 14, Kind>(C, R, coef, stride);
    case 16: return rz_row<V, 16, Kind>(C, R, coef, stride);
    default: return rz_row<V, 18, Kind>(C, R, coef, stride);
  }
}
static_assert(kMaxTerms == 18, "rz_row_terms instantiates N = 2, 4, ..., 18");

// Deposits the rows k0..k1 of a point at (ri, zi) with the window [k0, k1] x [l0, l1] and its tables in W.
template <int V>
CG_INLINE void rz_rows(const RZContext& C, double ri, double zi, long k0, long k1, long l0, long l1, RZWork& W) {
  const RZGrid& g = C.g;
  const Kernel& k = C.k;
  const int nth = C.nth;
  const long nrw = k1 - k0 + 1, nzw = l1 - l0 + 1, zs = nzw + kLanes;
  const bool gauss = k.type != KernelType::Lucy;
  for (long kk = k0; kk <= k1; ++kk) {
    const double r = (kk + 0.5) * g.dr;
    const double dr2 = (r - ri) * (r - ri);
    if (dr2 >= k.rc2) continue;
    // nodes of the row inside the cutoff circle; the range is widened by 1e-12 relative against rounding (a
    // node outside gets zero weight)
    long la, lb;
    if (!node_range(zi, std::sqrt(k.rc2 - dr2) * (1.0 + 1e-12), g.zlo, g.dz, g.nz, la, lb)) continue;
    la = std::max(la, l0);
    lb = std::min(lb, l1);
    if (lb < la) continue;
    // u-rule row factors (Gaussians: uwc e^{-(1 - u^2)(r - ri)^2/2w^2}; Lucy: uwc), times u^2, u^4
    const size_t ro = size_t(kk - k0) * size_t(nth);
    const double* rowf = gauss ? W.er.data() + ro : C.uwc.data();
    const double* rowf2 = gauss ? W.er2.data() + ro : C.uwc2.data();
    const double* rowf4 = gauss ? W.er4.data() + ro : C.uwc4.data();
    // the Jacobian polynomials of the row: Taylor if shorter than the Chebyshev ones at the row's largest tc^2
    const double two_rri = 2.0 * r * ri;
    const double tmax = two_rri > 0.0 ? std::min(kTcMax2, (k.rc2 - dr2) / (2.0 * two_rri)) : kTcMax2;
    const double xmax = tmax * C.u2max;
    int N = 1;
    while (N <= kMaxTerms && xmax > C.taylor_thr[N]) ++N;
    const double* poly = C.tay.data();
    double off = 0.0;
    if (N >= C.ncheb) {
      N = C.ncheb;
      poly = C.jac.data();
      off = 0.125;
    }
    N += N & 1;
    double* out = W.buf + size_t(kk) * size_t(g.nz) + size_t(la);
    const RZRowJob R{la,          lb - la + 1,         dr2,  two_rri, g.zlo + (la + 0.5) * g.dz - zi,
                     W.ez.data() + (la - l0), zs, rowf, rowf2, rowf4,
                     poly,        off,                 out};
    if (k.type == KernelType::Gaussian)
      rz_row_terms<V, 0>(N, C, R, W.coef.data(), g.nodes());
    else if (k.type == KernelType::ShiftedGaussian)
      rz_row_terms<V, 1>(N, C, R, W.coef.data(), g.nodes());
    else
      rz_row_terms<V, 2>(N, C, R, W.coef.data(), g.nodes());
  }
}

// Deposit one point at (x, y, z): sc (ns), vec (nv x 3 Cartesian), ten (nt x 9 Cartesian), all * scale; blocks
// of V lanes.
template <int V>
CG_INLINE void rz_point_impl(const RZContext& C, const double* x, const double* sc, const double* vec,
                             const double* ten, double scale, RZWork& W) {
  const RZGrid& g = C.g;
  const Kernel& k = C.k;
  const double ri = std::hypot(x[0], x[1]);
  const double zi = x[2];
  long k0, k1, l0, l1;
  if (!node_range(ri, k.rc, 0.0, g.dr, g.nr, k0, k1) || !node_range(zi, k.rc, g.zlo, g.dz, g.nz, l0, l1))
    return;
  const int nth = C.nth;
  const long nrw = k1 - k0 + 1, nzw = l1 - l0 + 1, zs = nzw + kLanes;
  if (k.type != KernelType::Lucy) {
    if (W.er.size() < size_t(nth) * nrw) {
      W.er.resize(size_t(nth) * nrw);
      W.er2.resize(size_t(nth) * nrw);
      W.er4.resize(size_t(nth) * nrw);
    }
    if (W.ez.size() < size_t(nth) * zs) W.ez.resize(size_t(nth) * zs);
    gauss_rows((k0 + 0.5) * g.dr - ri, g.dr, C.cz.data(), C.qqr.data(), C.uwc.data(), C.uwc2.data(), C.uwc4.data(),
               nth, nrw, W.er.data(), W.er2.data(), W.er4.data());
    gauss_table(g.zlo + (l0 + 0.5) * g.dz - zi, g.dz, C.cz.data(), C.qqz.data(), nth, nzw, W.ez.data(), zs);
    for (int j = 0; j < nth; ++j)  // zero padding (read by the lanes past a row)
      std::fill(W.ez.begin() + size_t(j) * zs + nzw, W.ez.begin() + size_t(j + 1) * zs, 0.0);
  }
  const double ca = ri > 0.0 ? x[0] / ri : 1.0, sa = ri > 0.0 ? x[1] / ri : 0.0;
  rz_coefficients(C, ca, sa, sc, vec, ten, scale, W.coef.data());
  rz_rows<V>(C, ri, zi, k0, k1, l0, l1, W);
}
CG_ISA_VARIANTS_LANES(void, rz_point,
                (const RZContext& C, const double* x, const double* sc, const double* vec, const double* ten,
                 double scale, RZWork& W),
                (C, x, sc, vec, ten, scale, W))

// Bin of a point of an (r, z) grid: its cell (clamped to the grid), numbered z-major, so that the static split
// of the sorted items between threads gives each a range of z with all r (near the axis the work per point is
// larger); nodes() for a non-finite point.
size_t rz_bin(const RZGrid& g, const double* p) {
  const double r = std::hypot(p[0], p[1]) / g.dr, z = (p[2] - g.zlo) / g.dz;
  if (!(std::isfinite(r) && std::isfinite(z))) return g.nodes();
  const long kk = static_cast<long>(std::min(r, double(g.nr - 1)));
  const long ll = static_cast<long>(std::clamp(z, 0.0, double(g.nz - 1)));
  return size_t(ll) * size_t(g.nr) + size_t(kk);
}

// Per-thread component-major buffers (ncomp, nodes) -> out_s (nodes, ns), out_v (nodes, nv, 3),
// out_t (nodes, nt, 9), summed in thread order.
void reduce_rz(const RZContext& C, const std::vector<std::vector<double>>& bufs, double* out_s, double* out_v,
               double* out_t, int nthr) {
  const size_t nodes = C.g.nodes();
  size_t c0 = 0;
  for (auto [out, nc] : {std::pair{out_s, C.ns}, std::pair{out_v, 3 * C.nv}, std::pair{out_t, 9 * C.nt}}) {
    if (nc) reduce_transposed(bufs, c0, nc, nodes, out, nthr);
    c0 += nc;
  }
}

// Deposit every item order[o] with body(item, W) over nthr threads, each into its own zeroed buffer, then
// reduce the buffers into out_s / out_v / out_t (deterministic: static schedule, reduction in thread order).
template <class Body>
void deposit_rz_parallel(const RZContext& C, const RZGrid& g, const std::vector<long>& order, int nthr,
                         double* out_s, double* out_v, double* out_t, Body body) {
  std::vector<std::vector<double>> bufs(nthr);
  const long N = static_cast<long>(order.size());
#pragma omp parallel num_threads(nthr)
  {
    const int tid = omp_get_thread_num();
    bufs[tid].assign(C.ncomp() * g.nodes() + kLanes, 0.0);
    RZWork W{bufs[tid].data(), std::vector<RZCoef>(C.ncomp()), {}, {}, {}, {}};
#pragma omp for schedule(static)
    for (long o = 0; o < N; ++o) body(order[o], W);
  }
  reduce_rz(C, bufs, out_s, out_v, out_t, nthr);
}

}  // namespace

void deposit_points_rz(const RZGrid& g, const Kernel& k, size_t n, const double* pos, size_t ns,
                       const double* sc, size_t nv, const double* vec, size_t nt, const double* ten,
                       double* out_s, double* out_v, double* out_t, int ntheta, int nthreads) {
  const int nthr = resolve_threads(nthreads);
  const RZContext C(g, k, ns, nv, nt, ntheta);
  const std::vector<long> order = bin_order(n, g.nodes(), [&](size_t i) { return rz_bin(g, pos + 3 * i); });
  const auto point = rz_point_for(active_isa());
  deposit_rz_parallel(C, g, order, nthr, out_s, out_v, out_t, [&](long i, RZWork& W) {
    const double* x = pos + 3 * i;
    if (!finite3(x)) return;
    point(C, x, sc ? sc + ns * i : nullptr, vec ? vec + 3 * nv * i : nullptr,
                   ten ? ten + 9 * nt * i : nullptr, 1.0, W);
  });
}

void deposit_segments_rz(const RZGrid& g, const Kernel& k, size_t nseg, const double* a, const double* b,
                         size_t nt, const double* ten, double* out_t, int ntheta,
                         double points_per_width, int nthreads) {
  const int nthr = resolve_threads(nthreads);
  const RZContext C(g, k, 0, 0, nt, ntheta);
  // Gauss-Legendre rules on [0, 1] for every number of points used (1..64)
  const int maxp = 64;
  std::vector<std::vector<double>> sx, sw;
  unit_gauss_rules(maxp, sx, sw);
  const std::vector<long> order = bin_order(nseg, g.nodes(), [&](size_t s) { return rz_bin(g, a + 3 * s); });
  const auto point = rz_point_for(active_isa());
  deposit_rz_parallel(C, g, order, nthr, nullptr, nullptr, out_t, [&](long s, RZWork& W) {
    const double* A = a + 3 * s;
    const double* Bp = b + 3 * s;
    if (!(finite3(A) && finite3(Bp))) return;
    const double e[3] = {Bp[0] - A[0], Bp[1] - A[1], Bp[2] - A[2]};
    const double len = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    int np = std::max(2, static_cast<int>(std::ceil(points_per_width * len / k.w)) + 1);
    np = std::min(np, maxp);
    for (int j = 0; j < np; ++j) {
      const double t = sx[np][j];
      const double x[3] = {A[0] + t * e[0], A[1] + t * e[1], A[2] + t * e[2]};
      point(C, x, nullptr, nullptr, ten + 9 * nt * s, sw[np][j], W);
    }
  });
}

}  // namespace cg
