#include "deposit.hpp"
#include "numerics.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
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

// Visiting order of n items by their bin key(i) in [0, nbins] (nbins: items to skip, last): a stable
// counting sort, so that consecutive items touch neighbouring parts of the accumulation buffers (cache
// locality), and the order, hence the result, is deterministic.
template <class Key>
std::vector<long> bin_order(size_t n, size_t nbins, Key key) {
  std::vector<size_t> bin(n), start(nbins + 2, 0);
  for (size_t i = 0; i < n; ++i) ++start[(bin[i] = key(i)) + 1];
  for (size_t c = 0; c <= nbins; ++c) start[c + 1] += start[c];
  std::vector<long> order(n);
  for (size_t i = 0; i < n; ++i) order[start[bin[i]]++] = static_cast<long>(i);
  return order;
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

// Node window of one axis for a support [x - ext_lo, x + ext_hi].
struct AxisWindow {
  long k0 = 0, k1 = -1;  // unwrapped index range (inclusive)
};

inline AxisWindow axis_window(double lo, double h, long n, bool periodic, double xmin, double xmax) {
  AxisWindow w;
  w.k0 = static_cast<long>(std::ceil((xmin - lo) / h - 0.5));
  w.k1 = static_cast<long>(std::floor((xmax - lo) / h - 0.5));
  if (!periodic) {
    w.k0 = std::max(w.k0, 0L);
    w.k1 = std::min(w.k1, n - 1);
  }
  return w;
}

inline long wrap(long k, long n) {
  if (k >= 0 && k < n) return k;  // the common case: no division
  const long m = k % n;
  return m < 0 ? m + n : m;
}

// Offsets d (node - x), d^2, wrapped node indices and (Gaussian kernels) e = exp(-d^2/2w^2) of the nodes of a
// window on one axis; the exps by the Gaussian recurrence (3 exps per axis).
struct AxisCache {
  std::vector<long> idx;
  std::vector<double> d, d2, e;
  void fill(const CartGrid& g, int ax, const AxisWindow& win, double x, const Kernel& k, bool exps) {
    const long cnt = std::max(0L, win.k1 - win.k0 + 1);
    idx.resize(cnt);
    d.resize(cnt);
    d2.resize(cnt);
    e.resize(cnt);
    for (long c = 0; c < cnt; ++c) {
      const long kk = win.k0 + c;
      idx[c] = g.periodic[ax] ? wrap(kk, g.n[ax]) : kk;
      const double dd = g.lo[ax] + (kk + 0.5) * g.h[ax] - x;
      d[c] = dd;
      d2[c] = dd * dd;
    }
    if (exps && cnt) gauss_row(d[0], g.h[ax], k.inv2w2, cnt, e.data());
  }
};

// Fill the three axis caches for a support spanning [lo[a] - rc, hi[a] + rc] around the reference point x
// (a particle: lo = hi = x; a segment: its bounding box). False if the support misses the grid.
inline bool fill_axes(AxisCache ax[3], const CartGrid& g, const Kernel& k, const double* x, const double* lo,
                      const double* hi, bool exps) {
  for (int a = 0; a < 3; ++a) {
    AxisWindow win = axis_window(g.lo[a], g.h[a], g.n[a], g.periodic[a], lo[a] - k.rc, hi[a] + k.rc);
    ax[a].fill(g, a, win, x[a], k, exps);
    if (ax[a].idx.empty()) return false;
  }
  return true;
}

// Adds one particle's Gaussian kernel (window caches ax) times q to buf (nodes): every z column of the window
// in full, the nodes outside the cutoff sphere masked to zero weight (no data-dependent branch or trip
// count per column, which would cost more in mispredictions than the extra nodes).  The z window may wrap
// once (periodic axis): nodes [0, m) of the window are iz0 + [0, m), the rest 0, 1, ...
CG_MULTIVERSION
void deposit_density_gauss(const CartGrid& g, const Kernel& k, const AxisCache* ax, double q, double* buf) {
  const size_t ny = size_t(g.n[1]), nz = size_t(g.n[2]);
  const size_t cx = ax[0].idx.size(), cy = ax[1].idx.size(), cz = ax[2].idx.size();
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

// Adds one particle's kernel (window caches ax) times its quantities qi (nq) to buf (nodes, nq) and, with
// gbuf, the kernel gradient times qi to gbuf (nodes, nq, 3).
CG_MULTIVERSION
void deposit_point_cart(const CartGrid& g, const Kernel& k, const AxisCache* ax, const double* qi, size_t nq,
                        double* buf, double* gbuf) {
  const bool gauss = k.type != KernelType::Lucy;
  const size_t ny = size_t(g.n[1]), nz = size_t(g.n[2]);
  const size_t cx = ax[0].idx.size(), cy = ax[1].idx.size();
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
      size_t c0 = 0, c1 = ax[2].idx.size();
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

}  // namespace

void deposit_points_cart(const CartGrid& g, const Kernel& k, size_t n, const double* pos, size_t nq,
                         const double* q, double* out, double* grad, int nthreads) {
  const int nt = resolve_threads(nthreads);
  const size_t nodes = g.nodes();
  std::vector<std::vector<double>> bufs(nt), gbufs(nt);
  const bool gauss = k.type != KernelType::Lucy;
  const long N = static_cast<long>(n);
#pragma omp parallel num_threads(nt)
  {
    const int tid = omp_get_thread_num();
    double* buf = thread_buffer(tid, out, bufs, nodes * nq);
    double* gbuf = grad ? thread_buffer(tid, grad, gbufs, nodes * nq * 3) : nullptr;
    AxisCache ax[3];
#pragma omp for schedule(static)
    for (long i = 0; i < N; ++i) {
      const double* x = pos + 3 * i;
      if (!finite3(x)) continue;
      if (!fill_axes(ax, g, k, x, x, x, gauss)) continue;
      if (nq == 1 && !gbuf && k.type == KernelType::Gaussian && ax[2].idx.size() <= size_t(g.n[2]))
        deposit_density_gauss(g, k, ax, q[i], buf);
      else
        deposit_point_cart(g, k, ax, q + nq * i, nq, buf, gbuf);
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
  const bool gauss = k.type != KernelType::Lucy;
  const long ny = g.n[1], nz = g.n[2];
  const long N = static_cast<long>(n);
#pragma omp parallel num_threads(nt)
  {
    const int tid = omp_get_thread_num();
    double* buf = thread_buffer(tid, out, bufs, nodes * 6);
    AxisCache ax[3];
#pragma omp for schedule(static)
    for (long i = 0; i < N; ++i) {
      const double* x = pos + 3 * i;
      if (!finite3(x)) continue;
      if (!fill_axes(ax, g, k, x, x, x, gauss)) continue;
      const double* vi = vel + 3 * i;
      const double mi = mass[i];
      for (size_t a = 0; a < ax[0].idx.size(); ++a) {
        const double dx2 = ax[0].d2[a];
        if (dx2 >= k.rc2) continue;
        for (size_t b = 0; b < ax[1].idx.size(); ++b) {
          const double dxy2 = dx2 + ax[1].d2[b];
          if (dxy2 >= k.rc2) continue;
          const double exy = gauss ? k.norm * ax[0].e[a] * ax[1].e[b] : 0.0;
          const size_t base = (size_t(ax[0].idx[a]) * ny + size_t(ax[1].idx[b])) * nz;
          for (size_t c = 0; c < ax[2].idx.size(); ++c) {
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
  }
  reduce_buffers(bufs, out, nodes * 6, nt);
}

void deposit_segments_cart(const CartGrid& g, const Kernel& k, size_t ns, const double* a,
                           const double* b, size_t nq, const double* q, double* out, int nthreads) {
  const int nt = resolve_threads(nthreads);
  const size_t nodes = g.nodes();
  std::vector<std::vector<double>> bufs(nt);
  const long ny = g.n[1], nz = g.n[2];
  const long NS = static_cast<long>(ns);
#pragma omp parallel num_threads(nt)
  {
    const int tid = omp_get_thread_num();
    double* buf = thread_buffer(tid, out, bufs, nodes * nq);
    AxisCache ax[3];
#pragma omp for schedule(static)
    for (long s = 0; s < NS; ++s) {
      const double* A = a + 3 * s;
      const double* Bp = b + 3 * s;
      if (!(finite3(A) && finite3(Bp))) continue;
      const double e[3] = {Bp[0] - A[0], Bp[1] - A[1], Bp[2] - A[2]};
      const double blo[3] = {std::min(A[0], Bp[0]), std::min(A[1], Bp[1]), std::min(A[2], Bp[2])};
      const double bhi[3] = {std::max(A[0], Bp[0]), std::max(A[1], Bp[1]), std::max(A[2], Bp[2])};
      if (!fill_axes(ax, g, k, A, blo, bhi, false)) continue;
      const double* qs = q + nq * s;
      for (size_t ia = 0; ia < ax[0].idx.size(); ++ia)
        for (size_t ib = 0; ib < ax[1].idx.size(); ++ib) {
          const size_t base = (size_t(ax[0].idx[ia]) * ny + size_t(ax[1].idx[ib])) * nz;
          for (size_t ic = 0; ic < ax[2].idx.size(); ++ic) {
            const double p[3] = {ax[0].d[ia], ax[1].d[ib], ax[2].d[ic]};
            const double w = k.psi(p, e);
            if (w == 0.0) continue;
            double* o = buf + (base + size_t(ax[2].idx[ic])) * nq;
            for (size_t c = 0; c < nq; ++c) o[c] += w * qs[c];
          }
        }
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
// point (no square root or division per point).  Nodes with tc > 1/2 (theta_c > 60 degrees: within ~r_c of
// the axis) use Gauss-Legendre in theta on [0, theta_c].
//
// Vectorisation: a grid row of the window is done in blocks of kLanes consecutive nodes held in vector
// registers (GCC vector extensions, lowered to whatever width the multiversioned clone has), through the
// whole pipeline: geometry, the u-rule sum over the quadrature points, the moments and the accumulation of
// every output component.  Lanes past the row's end are masked to zero weight (they add zeros to the buffer
// nodes that follow, which has kLanes of slack at its end).
constexpr double kTcMax2 = 0.25;
constexpr int kMaxTheta = 256;  // most quadrature points per azimuthal rule
constexpr int kMaxTerms = 18;   // most terms of a Jacobian polynomial
constexpr int kLanes = 8;

// A block of kLanes nodes (helpers take vectors by reference: no vector values cross a call boundary of the
// baseline ABI).
typedef double vd __attribute__((vector_size(kLanes * sizeof(double))));
inline void vload(vd& v, const double* p) { std::memcpy(&v, p, sizeof v); }
inline void vstore(double* p, const vd& v) { std::memcpy(p, &v, sizeof v); }
inline void vsqrt(vd& x) {
  for (int i = 0; i < kLanes; ++i) x[i] = std::sqrt(x[i]);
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

struct RZContext {
  const RZGrid& g;
  const Kernel& k;
  size_t ns, nv, nt;
  int nth;
  std::vector<double> gx, gw;  // Gauss-Legendre on [-1, 1] (theta rule)
  // u rule on [0, 1]: u^2, u^4, weight factor uwc (Gaussians: norm uw e^{-rc^2 u^2/2w^2}; Lucy: uw), shift
  // term norm uw shift, the exponent factor cz = (1 - u^2)/2w^2 of the per-axis Gaussian tables and its
  // recurrence factors e^{-2 h^2 cz} for h = dr, dz; Jacobian polynomials (nth, kMaxTerms) and their lengths
  std::vector<double> u2, u4, uwc, ush, cz, qqr, qqz, jac;
  std::vector<int> njac;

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
    }
  }
  size_t ncomp() const { return ns + 3 * nv + 9 * nt; }
};

struct RZWork {
  double* buf;               // component-major accumulation buffer (ncomp, nodes)
  std::vector<RZCoef> coef;  // output components of the point being deposited
  std::vector<double> er;    // Gaussian table of the window rows (nth, rows)
  std::vector<double> ez;    // Gaussian table of the window columns (nth, columns + kLanes), zero padded
  std::vector<double> rowf;  // u-rule weight factors of one row (nth)
};

// Output coefficients of a point at azimuth (cos, sin) = (ca, sa): scalars sc (ns), Cartesian vectors vec
// (nv x 3) and tensors ten (nt x 9, row-major), rotated into the point's local (r, theta, z) frame, times
// scale.  Vectors: (M1 v_r, M1 v_theta, M0 v_z); tensors with <sin^2> = M0 - M2.
void rz_coefficients(const RZContext& C, double ca, double sa, const double* sc, const double* vec,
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
inline bool node_range(double x, double ext, double lo, double h, long n, long& i0, long& i1) {
  i0 = std::max(0L, ceil_index((x - ext - lo) / h - 0.5));
  i1 = std::min(n - 1, floor_index((x + ext - lo) / h - 0.5));
  return i0 <= i1;
}

// v[j stride + i] = exp(-(x0 + i h)^2 c[j]), i < n, j < nc, with qq[j] = exp(-2 h^2 c[j]): the Gaussian
// recurrence of gauss_row for nc exponent factors at once (vectorised over j).
CG_MULTIVERSION
void gauss_table(double x0, double h, const double* c, const double* qq, int nc, long n, double* v,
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

// Polynomial sum_{n < N} b[n] s^n by Estrin's scheme (depth log2 N instead of N - 1 dependent steps), with
// pw[k] = s^(2^k) precomputed.
constexpr int pow2_below(int n) { return n <= 2 ? 1 : 2 * pow2_below((n + 1) / 2); }
constexpr int log2_of(int n) { return n <= 1 ? 0 : 1 + log2_of(n / 2); }
template <int N>
__attribute__((always_inline)) inline void estrin(const double* b, const vd* pw, vd& out) {
  if constexpr (N == 1) {
    out = pw[0] * 0.0 + b[0];
  } else if constexpr (N == 2) {
    out = b[0] + b[1] * pw[0];
  } else {
    constexpr int H = pow2_below(N);
    vd lo, hi;
    estrin<H>(b, pw, lo);
    estrin<N - H>(b + H, pw, hi);
    out = lo + pw[log2_of(H)] * hi;
  }
}

// The Jacobian polynomial of a quadrature point: b with d terms, Lo <= d <= Hi (binary search down to the
// instance d).
template <int Lo, int Hi>
__attribute__((always_inline)) inline void jacobian(int d, const double* b, const vd* pw, vd& out) {
  if constexpr (Lo == Hi) {
    estrin<Lo>(b, pw, out);
  } else {
    constexpr int M = (Lo + Hi) / 2;
    if (d <= M)
      jacobian<Lo, M>(d, b, pw, out);
    else
      jacobian<M + 1, Hi>(d, b, pw, out);
  }
}

// Lucy kernel values v at squared distances d2 (lanes).
inline void lucy_values(const Kernel& k, const vd& d2, vd& v) {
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
// node la; kernel column factors z (nth rows of stride zs, starting at node la), u-rule row factors rowf.
struct RZRowJob {
  long la, n;
  double dr2, two_rri, dz0;
  const double* z;
  long zs;
  const double* rowf;
  double* out;  // buffer at node (kk, la) of component 0
};

// Sums s0, s1, s2 of f = G J, f u^2, f u^4 over the u-rule points of a block of nodes: G the kernel factors
// (Gaussians: the row factor times the column table z; Lucy: phi(A0 + span u^2)), J the Jacobian polynomials
// at the powers pw of s = tc2 - 1/8.
template <bool Lucy>
__attribute__((always_inline)) inline void u_rule_sums(const RZContext& C, const double* rowf, const double* z,
                                                       long zs, const vd& A0, const vd& span, const vd* pw,
                                                       vd& s0, vd& s1, vd& s2) {
  vd G, p;
  for (int j = 0; j < C.nth; ++j) {
    jacobian<1, kMaxTerms>(C.njac[j], C.jac.data() + size_t(j) * kMaxTerms, pw, p);
    if constexpr (Lucy) {
      lucy_values(C.k, A0 + span * C.u2[j], G);
      G *= C.uwc[j];
    } else {
      vload(G, z + j * zs);
      G = rowf[j] * G - C.ush[j];
    }
    const vd f = G * p;
    s0 += f;
    s1 += f * C.u2[j];
    s2 += f * C.u4[j];
  }
}

// Deposits a row in blocks of kLanes nodes (lanes past the row masked): geometry, u-rule moments (theta rule
// for the nodes with theta_c > 60 degrees), accumulation of all components.
__attribute__((always_inline)) inline void rz_row(const RZContext& C, const RZRowJob& R, const RZCoef* coef,
                                                  size_t stride) {
  const Kernel& k = C.k;
  // some node of the row has theta_c > 60 degrees (tc2 > 1/4 at the smallest A0 = dr2)
  const bool theta = k.rc2 - R.dr2 > kTcMax2 * 2.0 * R.two_rri;
  const double inv = R.two_rri > 0.0 ? 1.0 / (2.0 * R.two_rri) : 0.0;
  const size_t ncomp = C.ncomp();
  const vd zero = {};
  for (long l0 = 0; l0 < R.n; l0 += kLanes) {
    vd idx = zero;
    for (int i = 0; i < kLanes; ++i) idx[i] = double(l0 + i);
    const vd dzv = R.dz0 + idx * C.g.dz;
    const vd A0 = R.dr2 + dzv * dzv;
    const vd span = idx < double(R.n) ? k.rc2 - A0 : zero - 1.0;  // rc^2 - A0; lanes past the row: outside
    // sin^2(theta_c/2) (2 for a point on the axis; 0 outside the cutoff)
    const vd tc2 = span > 0.0 ? (R.two_rri > 0.0 ? span * inv : zero + 2.0) : zero;
    const vd t = tc2 > kTcMax2 ? zero + kTcMax2 : tc2;
    vd pw[log2_of(kMaxTerms) + 1] = {t - 0.125};  // powers s^(2^k) of s = t - 1/8
    for (int q = 1; q <= log2_of(kMaxTerms); ++q) pw[q] = pw[q - 1] * pw[q - 1];
    vd s0 = zero, s1 = zero, s2 = zero;
    if (k.type == KernelType::Lucy)
      u_rule_sums<true>(C, R.rowf, R.z + l0, R.zs, A0, span, pw, s0, s1, s2);
    else
      u_rule_sums<false>(C, R.rowf, R.z + l0, R.zs, A0, span, pw, s0, s1, s2);
    vd fac = t;
    vsqrt(fac);
    fac *= 2.0 / M_PI;
    vd M0 = fac * s0, M1 = fac * (s0 - 2.0 * t * s1), M2 = fac * (s0 - 4.0 * t * s1 + 4.0 * t * t * s2);
    if (theta)
      for (int i = 0; i < kLanes; ++i)
        if (tc2[i] > kTcMax2) {
          double a = 0.0, b = 0.0, c = 0.0;
          theta_rule(C, A0[i], R.two_rri, a, b, c);
          M0[i] = a;
          M1[i] = b;
          M2[i] = c;
        }
    for (size_t c = 0; c < ncomp; ++c) {
      double* o = R.out + c * stride + l0;
      vd v;
      vload(v, o);
      vstore(o, v + coef[c].a * M0 + coef[c].b * M1 + coef[c].c * M2);
    }
  }
}

// Deposits the rows k0..k1 of a point at (ri, zi) with the window [k0, k1] x [l0, l1] and its tables in W.
CG_MULTIVERSION
void rz_rows(const RZContext& C, double ri, double zi, long k0, long k1, long l0, long l1, RZWork& W) {
  const RZGrid& g = C.g;
  const Kernel& k = C.k;
  const long nrw = k1 - k0 + 1, nzw = l1 - l0 + 1, zs = nzw + kLanes;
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
    for (int j = 0; j < C.nth; ++j)
      W.rowf[j] = k.type != KernelType::Lucy ? C.uwc[j] * W.er[size_t(j) * nrw + size_t(kk - k0)] : C.uwc[j];
    double* out = W.buf + size_t(kk) * size_t(g.nz) + size_t(la);
    const RZRowJob R{la, lb - la + 1, dr2, 2.0 * r * ri, g.zlo + (la + 0.5) * g.dz - zi, W.ez.data() + (la - l0),
                     zs, W.rowf.data(), out};
    rz_row(C, R, W.coef.data(), g.nodes());
  }
}

// Deposit one point at (x, y, z): sc (ns), vec (nv x 3 Cartesian), ten (nt x 9 Cartesian), all * scale.
void deposit_one_rz(const RZContext& C, const double* x, const double* sc, const double* vec,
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
  W.rowf.resize(nth);
  if (k.type != KernelType::Lucy) {
    W.er.resize(size_t(nth) * nrw);
    W.ez.resize(size_t(nth) * zs);
    gauss_table((k0 + 0.5) * g.dr - ri, g.dr, C.cz.data(), C.qqr.data(), nth, nrw, W.er.data(), nrw);
    gauss_table(g.zlo + (l0 + 0.5) * g.dz - zi, g.dz, C.cz.data(), C.qqz.data(), nth, nzw, W.ez.data(), zs);
    for (int j = 0; j < nth; ++j)  // zero padding (read by the lanes past a row)
      std::fill(W.ez.begin() + size_t(j) * zs + nzw, W.ez.begin() + size_t(j + 1) * zs, 0.0);
  }
  const double ca = ri > 0.0 ? x[0] / ri : 1.0, sa = ri > 0.0 ? x[1] / ri : 0.0;
  rz_coefficients(C, ca, sa, sc, vec, ten, scale, W.coef.data());
  rz_rows(C, ri, zi, k0, k1, l0, l1, W);
}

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
    RZWork W{bufs[tid].data(), std::vector<RZCoef>(C.ncomp()), {}, {}, {}};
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
  deposit_rz_parallel(C, g, order, nthr, out_s, out_v, out_t, [&](long i, RZWork& W) {
    const double* x = pos + 3 * i;
    if (!finite3(x)) return;
    deposit_one_rz(C, x, sc ? sc + ns * i : nullptr, vec ? vec + 3 * nv * i : nullptr,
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
      deposit_one_rz(C, x, nullptr, nullptr, ten + 9 * nt * s, sw[np][j], W);
    }
  });
}

}  // namespace cg
