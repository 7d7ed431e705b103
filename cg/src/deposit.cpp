#include "deposit.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace cg {

int max_threads() { return omp_get_max_threads(); }

static int resolve_threads(int nthreads) { return nthreads > 0 ? nthreads : omp_get_max_threads(); }

// Sum per-thread buffers into out (in thread order, parallel over entries: deterministic).
static void reduce_buffers(std::vector<std::vector<double>>& bufs, double* out, size_t len, int nt) {
  const long L = static_cast<long>(len);
#pragma omp parallel for schedule(static) num_threads(nt)
  for (long e = 0; e < L; ++e) {
    double s = out[e];
    for (auto& b : bufs) s += b[e];
    out[e] = s;
  }
}

namespace {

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
  long m = k % n;
  return m < 0 ? m + n : m;
}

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
      if (exps) e[c] = std::exp(-dd * dd * k.inv2w2);
    }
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

}  // namespace

void deposit_points_cart(const CartGrid& g, const Kernel& k, size_t n, const double* pos, size_t nq,
                         const double* q, double* out, double* grad, int nthreads) {
  const int nt = resolve_threads(nthreads);
  const size_t nodes = g.nodes();
  std::vector<std::vector<double>> bufs(nt), gbufs(nt);
  const bool gauss = k.type != KernelType::Lucy;
  const long ny = g.n[1], nz = g.n[2];
  const long N = static_cast<long>(n);
#pragma omp parallel num_threads(nt)
  {
    const int tid = omp_get_thread_num();
    bufs[tid].assign(nodes * nq, 0.0);
    if (grad) gbufs[tid].assign(nodes * nq * 3, 0.0);
    double* buf = bufs[tid].data();
    double* gbuf = grad ? gbufs[tid].data() : nullptr;
    AxisCache ax[3];
#pragma omp for schedule(static)
    for (long i = 0; i < N; ++i) {
      const double* x = pos + 3 * i;
      if (!(std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]))) continue;
      if (!fill_axes(ax, g, k, x, x, x, gauss)) continue;
      const double* qi = q + nq * i;
      const size_t cx = ax[0].idx.size(), cy = ax[1].idx.size(), cz = ax[2].idx.size();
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
          size_t c0 = 0, c1 = cz;
          while (c0 < c1 && dxy2 + dz2[c0] >= k.rc2) ++c0;
          while (c1 > c0 && dxy2 + dz2[c1 - 1] >= k.rc2) --c1;
          if (c0 == c1) continue;
          if (nq == 1 && !gbuf && k.type == KernelType::Gaussian) {
            const double s0 = qi[0] * exy;
            double* row = buf + base;
            if (size_t(iz[c1 - 1] - iz[c0]) == c1 - 1 - c0) {  // no periodic wrap: contiguous, vectorisable
              double* r0 = row + iz[c0];
              const double* e0 = ez + c0;
              const size_t len = c1 - c0;
#pragma omp simd
              for (size_t c = 0; c < len; ++c) r0[c] += s0 * e0[c];
            } else {
              for (size_t c = c0; c < c1; ++c) row[iz[c]] += s0 * ez[c];
            }
            continue;
          }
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
    bufs[tid].assign(nodes * 6, 0.0);
    double* buf = bufs[tid].data();
    AxisCache ax[3];
#pragma omp for schedule(static)
    for (long i = 0; i < N; ++i) {
      const double* x = pos + 3 * i;
      if (!(std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]))) continue;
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
    bufs[tid].assign(nodes * nq, 0.0);
    double* buf = bufs[tid].data();
    AxisCache ax[3];
#pragma omp for schedule(static)
    for (long s = 0; s < NS; ++s) {
      const double* A = a + 3 * s;
      const double* Bp = b + 3 * s;
      bool bad = false;
      for (int d = 0; d < 3; ++d)
        if (!(std::isfinite(A[d]) && std::isfinite(Bp[d]))) bad = true;
      if (bad) continue;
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
// the Gaussian kernels separable exps, exp(-d^2/2w^2) = e^{-dr^2/2w^2} e^{-dz^2/2w^2} e^{-rc^2u^2/2w^2}
// e^{dr^2u^2/2w^2} e^{dz^2u^2/2w^2}, precomputed per grain per r row and z column.  Nodes with tc > 1/2
// (theta_c > 60 degrees: within ~r_c of the axis) use Gauss-Legendre in theta on [0, theta_c].
constexpr double kTcMax2 = 0.25;

struct RZContext {
  const RZGrid& g;
  const Kernel& k;
  std::vector<double> gx, gw;  // Gauss-Legendre on [-1, 1] (theta rule)
  size_t ns, nv, nt;
  std::vector<double> u2, uw, cu;  // u rule on [0, 1]: u^2, weights, exp(-rc^2 u^2/2w^2)
  void init(int ntheta) {
    gauss_legendre(ntheta, gx, gw);
    const int n = static_cast<int>(gx.size());
    u2.resize(n);
    uw.resize(n);
    cu.resize(n);
    for (int j = 0; j < n; ++j) {
      const double u = 0.5 * (1.0 + gx[j]);
      u2[j] = u * u;
      uw[j] = 0.5 * gw[j];
      cu[j] = std::exp(-k.rc2 * k.inv2w2 * u2[j]);
    }
  }
};

struct RZBuffers {
  double* s;
  double* v;
  double* t;
  std::vector<double> vloc, tloc;  // local-frame components of the point being deposited
  std::vector<double> er, ez, ru, zu;  // separable exps of the point being deposited
};

// Deposit one point at (x, y, z): sc (ns), vec (nv x 3 Cartesian), ten (nt x 9 Cartesian), all * scale.
inline void deposit_one_rz(const RZContext& C, const double* x, const double* sc, const double* vec,
                           const double* ten, double scale, RZBuffers& B) {
  const RZGrid& g = C.g;
  const Kernel& k = C.k;
  const double ri = std::hypot(x[0], x[1]);
  const double zi = x[2];
  double ca = 1.0, sa = 0.0;
  if (ri > 0.0) {
    ca = x[0] / ri;
    sa = x[1] / ri;
  }
  // local frame of the point: e_r' = (ca, sa, 0), e_t' = (-sa, ca, 0), e_z
  for (size_t c = 0; c < C.nv; ++c) {
    const double* v = vec + 3 * c;
    B.vloc[3 * c + 0] = scale * (ca * v[0] + sa * v[1]);
    B.vloc[3 * c + 1] = scale * (-sa * v[0] + ca * v[1]);
    B.vloc[3 * c + 2] = scale * v[2];
  }
  for (size_t c = 0; c < C.nt; ++c) {
    const double* T = ten + 9 * c;
    const double R[3][3] = {{ca, sa, 0.0}, {-sa, ca, 0.0}, {0.0, 0.0, 1.0}};
    for (int p = 0; p < 3; ++p)
      for (int q = 0; q < 3; ++q) {
        double s = 0.0;
        for (int u = 0; u < 3; ++u)
          for (int v = 0; v < 3; ++v) s += R[p][u] * T[3 * u + v] * R[q][v];
        B.tloc[9 * c + 3 * p + q] = scale * s;
      }
  }
  long k0 = static_cast<long>(std::ceil((ri - k.rc) / g.dr - 0.5));
  long k1 = static_cast<long>(std::floor((ri + k.rc) / g.dr - 0.5));
  k0 = std::max(k0, 0L);
  k1 = std::min(k1, g.nr - 1);
  long l0 = static_cast<long>(std::ceil((zi - k.rc - g.zlo) / g.dz - 0.5));
  long l1 = static_cast<long>(std::floor((zi + k.rc - g.zlo) / g.dz - 0.5));
  l0 = std::max(l0, 0L);
  l1 = std::min(l1, g.nz - 1);
  const int nth = static_cast<int>(C.gx.size());
  const bool gauss = k.type != KernelType::Lucy;
  if (k1 < k0 || l1 < l0) return;
  if (gauss) {
    const long nrw = k1 - k0 + 1, nzw = l1 - l0 + 1;
    B.er.resize(nrw);
    B.ez.resize(nzw);
    B.ru.resize(nrw * nth);
    B.zu.resize(nzw * nth);
    for (long a = 0; a < nrw; ++a) {
      const double d = (k0 + a + 0.5) * g.dr - ri;
      const double x = d * d * k.inv2w2;
      B.er[a] = std::exp(-x);
      for (int j = 0; j < nth; ++j) B.ru[a * nth + j] = x < 2.0 * k.rc2 * k.inv2w2 ? std::exp(x * C.u2[j]) : 0.0;
    }
    for (long b = 0; b < nzw; ++b) {
      const double d = g.zlo + (l0 + b + 0.5) * g.dz - zi;
      const double x = d * d * k.inv2w2;
      B.ez[b] = std::exp(-x);
      for (int j = 0; j < nth; ++j) B.zu[b * nth + j] = x < 2.0 * k.rc2 * k.inv2w2 ? std::exp(x * C.u2[j]) : 0.0;
    }
  }
  for (long kk = k0; kk <= k1; ++kk) {
    const double r = (kk + 0.5) * g.dr;
    const double dr2 = (r - ri) * (r - ri);
    if (dr2 >= k.rc2) continue;
    const double two_rri = 2.0 * r * ri;
    for (long ll = l0; ll <= l1; ++ll) {
      const double dzv = g.zlo + (ll + 0.5) * g.dz - zi;
      const double A0 = dr2 + dzv * dzv;
      if (A0 >= k.rc2) continue;
      double M0 = 0.0, M1 = 0.0, M2 = 0.0;
      const double tc2 = two_rri > 0.0 ? (k.rc2 - A0) / (2.0 * two_rri) : 2.0;
      if (tc2 <= kTcMax2) {
        // u rule
        const double span = k.rc2 - A0;
        const double* ru = gauss ? B.ru.data() + (kk - k0) * nth : nullptr;
        const double* zu = gauss ? B.zu.data() + (ll - l0) * nth : nullptr;
        const double pre = gauss ? k.norm * B.er[kk - k0] * B.ez[ll - l0] : 0.0;
        const double sh = k.norm * k.shift;
        const double* u2 = C.u2.data();
        const double* uw = C.uw.data();
        const double* cu = C.cu.data();
        if (gauss) {
#pragma omp simd reduction(+ : M0, M1, M2)
          for (int j = 0; j < nth; ++j) {
            const double tu = tc2 * u2[j];
            const double ct = 1.0 - 2.0 * tu;
            const double f = uw[j] * (pre * cu[j] * ru[j] * zu[j] - sh) / std::sqrt(1.0 - tu);
            M0 += f;
            M1 += f * ct;
            M2 += f * ct * ct;
          }
        } else {
          for (int j = 0; j < nth; ++j) {
            const double tu = tc2 * u2[j];
            const double ct = 1.0 - 2.0 * tu;
            const double f = uw[j] * k.value(A0 + span * u2[j]) / std::sqrt(1.0 - tu);
            M0 += f;
            M1 += f * ct;
            M2 += f * ct * ct;
          }
        }
        const double fac = 2.0 * std::sqrt(tc2) / M_PI;
        M0 *= fac;
        M1 *= fac;
        M2 *= fac;
      } else {
        double thc = M_PI;
        if (two_rri > 0.0) {
          const double kap = 1.0 - (k.rc2 - A0) / two_rri;
          if (kap > -1.0) thc = std::acos(kap);
        }
        const double half = 0.5 * thc;
        for (int j = 0; j < nth; ++j) {
          const double th = half * (1.0 + C.gx[j]);
          const double ct = std::cos(th);
          const double f = C.gw[j] * k.value(A0 + two_rri * (1.0 - ct));
          M0 += f;
          M1 += f * ct;
          M2 += f * ct * ct;
        }
        const double fac = half / M_PI;  // (1/pi) int_0^thc = (1/pi)(thc/2) sum w_j f_j
        M0 *= fac;
        M1 *= fac;
        M2 *= fac;
      }
      const double S2 = M0 - M2;  // <sin^2>
      const size_t node = size_t(kk) * size_t(g.nz) + size_t(ll);
      if (C.ns) {
        double* o = B.s + node * C.ns;
        for (size_t c = 0; c < C.ns; ++c) o[c] += scale * M0 * sc[c];
      }
      if (C.nv) {
        double* o = B.v + node * C.nv * 3;
        for (size_t c = 0; c < C.nv; ++c) {
          const double* v = B.vloc.data() + 3 * c;
          o[3 * c + 0] += M1 * v[0];
          o[3 * c + 1] += M1 * v[1];
          o[3 * c + 2] += M0 * v[2];
        }
      }
      if (C.nt) {
        double* o = B.t + node * C.nt * 9;
        for (size_t c = 0; c < C.nt; ++c) {
          const double* T = B.tloc.data() + 9 * c;
          double* oc = o + 9 * c;
          oc[0] += M2 * T[0] + S2 * T[4];  // rr
          oc[1] += M2 * T[1] - S2 * T[3];  // r theta
          oc[2] += M1 * T[2];              // r z
          oc[3] += M2 * T[3] - S2 * T[1];  // theta r
          oc[4] += S2 * T[0] + M2 * T[4];  // theta theta
          oc[5] += M1 * T[5];              // theta z
          oc[6] += M1 * T[6];              // z r
          oc[7] += M1 * T[7];              // z theta
          oc[8] += M0 * T[8];              // z z
        }
      }
    }
  }
}

}  // namespace

void deposit_points_rz(const RZGrid& g, const Kernel& k, size_t n, const double* pos, size_t ns,
                       const double* sc, size_t nv, const double* vec, size_t nt, const double* ten,
                       double* out_s, double* out_v, double* out_t, int ntheta, int nthreads) {
  const int nthr = resolve_threads(nthreads);
  RZContext C{g, k, {}, {}, ns, nv, nt, {}, {}, {}};
  C.init(ntheta);
  const size_t nodes = g.nodes();
  std::vector<std::vector<double>> bs(nthr), bv(nthr), bt(nthr);
  const long N = static_cast<long>(n);
#pragma omp parallel num_threads(nthr)
  {
    const int tid = omp_get_thread_num();
    bs[tid].assign(nodes * ns, 0.0);
    bv[tid].assign(nodes * nv * 3, 0.0);
    bt[tid].assign(nodes * nt * 9, 0.0);
    RZBuffers B{bs[tid].data(), bv[tid].data(), bt[tid].data(), std::vector<double>(3 * nv),
                std::vector<double>(9 * nt), {}, {}, {}, {}};
#pragma omp for schedule(static)
    for (long i = 0; i < N; ++i) {
      const double* x = pos + 3 * i;
      if (!(std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]))) continue;
      deposit_one_rz(C, x, sc ? sc + ns * i : nullptr, vec ? vec + 3 * nv * i : nullptr,
                     ten ? ten + 9 * nt * i : nullptr, 1.0, B);
    }
  }
  if (ns) reduce_buffers(bs, out_s, nodes * ns, nthr);
  if (nv) reduce_buffers(bv, out_v, nodes * nv * 3, nthr);
  if (nt) reduce_buffers(bt, out_t, nodes * nt * 9, nthr);
}

void deposit_segments_rz(const RZGrid& g, const Kernel& k, size_t nseg, const double* a, const double* b,
                         size_t nt, const double* ten, double* out_t, int ntheta,
                         double points_per_width, int nthreads) {
  const int nthr = resolve_threads(nthreads);
  RZContext C{g, k, {}, {}, 0, 0, nt, {}, {}, {}};
  C.init(ntheta);
  // Gauss-Legendre rules on [0, 1] for every number of points used (1..64)
  const int maxp = 64;
  std::vector<std::vector<double>> sx(maxp + 1), sw(maxp + 1);
  for (int p = 1; p <= maxp; ++p) {
    gauss_legendre(p, sx[p], sw[p]);
    for (int j = 0; j < p; ++j) {
      sx[p][j] = 0.5 * (1.0 + sx[p][j]);
      sw[p][j] *= 0.5;
    }
  }
  const size_t nodes = g.nodes();
  std::vector<std::vector<double>> bt(nthr);
  const long NS = static_cast<long>(nseg);
#pragma omp parallel num_threads(nthr)
  {
    const int tid = omp_get_thread_num();
    bt[tid].assign(nodes * nt * 9, 0.0);
    RZBuffers B{nullptr, nullptr, bt[tid].data(), {}, std::vector<double>(9 * nt), {}, {}, {}, {}};
#pragma omp for schedule(static)
    for (long s = 0; s < NS; ++s) {
      const double* A = a + 3 * s;
      const double* Bp = b + 3 * s;
      bool bad = false;
      for (int d = 0; d < 3; ++d)
        if (!(std::isfinite(A[d]) && std::isfinite(Bp[d]))) bad = true;
      if (bad) continue;
      const double e[3] = {Bp[0] - A[0], Bp[1] - A[1], Bp[2] - A[2]};
      const double len = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
      int np = std::max(2, static_cast<int>(std::ceil(points_per_width * len / k.w)) + 1);
      np = std::min(np, maxp);
      for (int j = 0; j < np; ++j) {
        const double t = sx[np][j];
        const double x[3] = {A[0] + t * e[0], A[1] + t * e[1], A[2] + t * e[2]};
        deposit_one_rz(C, x, nullptr, nullptr, ten + 9 * nt * s, sw[np][j], B);
      }
    }
  }
  if (nt) reduce_buffers(bt, out_t, nodes * nt * 9, nthr);
}

}  // namespace cg
