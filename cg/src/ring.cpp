// cg native core: contact-stress segments on (r, z) grids with the azimuthally averaged *untruncated*
// Gaussian ("ring" method, no Python dependency).
//
// For a point source at (r_s, z_s, alpha_s) the azimuthal average of N exp(-d^2/2w^2), N = (2 pi w^2)^-3/2,
// at the node (r, z) is closed-form (d^2 = (r - r_s)^2 + (z - z_s)^2 + 2 r r_s (1 - cos theta)):
//   <phi>          = N e^{-(z-z_s)^2/2w^2} e^{-(r-r_s)^2/2w^2} I0e(k)            (k = r r_s / w^2)
//   <phi cos>      = ...                                       I1e(k)
//   <phi sin^2>    = ...                                       I1e(k) / k        (-> 1/2 at k = 0)
// (I_n e = e^{-k} I_n(k)), i.e. the kernel of a grid node factorises into a radial factor (per grid row)
// times e^{-(z-z_s)^2/2w^2} (per grid column).  The line integral along a segment is done by Gauss-Legendre
// in the segment parameter; per segment the deposit is then a rank-n_s update of the (r, z) window:
//   out_c(r_k, z_l) += sum_j coef_cj(r_k) h_j(z_l),
// computed with one exp pair per point and axis (Gaussian recurrences), table-interpolated Bessel
// functions, and a contiguous, branch-free innermost loop over z.  The window is the (r, z) box of the
// points +- window*w (default 6 w: what is dropped is below e^{-18} of the peak pointwise and < 1e-7 of the
// total).  The 3D mass of every point kernel is 1, so the space integrals of sigma_c are exact.
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "deposit.hpp"
#include "numerics.hpp"

namespace cg {

namespace {

// e^{-x} I_nu(x) for nu = 0, 1 (accurate to ~1e-15 relative).
double bessel_ie(int nu, double x) {
  if (x < 500.0) return std::cyl_bessel_i(double(nu), x) * std::exp(-x);
  // asymptotic series: (2 pi x)^-1/2 sum_k (-1)^k a_k / x^k, a_k = prod_{m=1..k} (4 nu^2 - (2m-1)^2) / (k! 8^k)
  const double mu = 4.0 * nu * nu;
  double term = 1.0, sum = 1.0;
  for (int k = 1; k < 30; ++k) {
    term *= -(mu - (2.0 * k - 1) * (2.0 * k - 1)) / (k * 8.0 * x);
    sum += term;
    if (std::fabs(term) < 1e-17) break;
  }
  return sum / std::sqrt(2.0 * M_PI * x);
}

// Tables of I0e, I1e, I1e/x: uniform in x on [0, X1] and uniform in y = X1/x on (0, 1] (for x > X1, where
// sqrt(2 pi x) I_nu e(x) is a smooth function of y), 4-point Lagrange interpolation.
struct BesselTable {
  static constexpr double X1 = 32.0;
  static constexpr int NX = 32 * 64;  // step 1/64
  static constexpr int NY = 2048;     // step 1/2048 in y
  std::vector<double> a0, a1, a2;     // x-table: I0e, I1e, I1e/x at x_i = i/64, i = -1..NX+2
  std::vector<double> b0, b1;         // y-table: sqrt(2 pi x) I0e, I1e at y_i = i/NY, i = -1..NY+2
  BesselTable() {
    const double hx = X1 / NX;
    for (int i = -1; i <= NX + 2; ++i) {
      // ghost node at x = -hx: I0 even, I1 odd, I1/x even, and the factor e^{-x} at negative x
      const double x = std::fabs(i * hx);
      const double s = i < 0 ? -1.0 : 1.0;
      const double f = i < 0 ? std::exp(2.0 * x) : 1.0;
      a0.push_back(f * bessel_ie(0, x));
      a1.push_back(s * f * bessel_ie(1, x));
      a2.push_back(x > 0 ? f * bessel_ie(1, x) / x : 0.5);
    }
    for (int i = -1; i <= NY + 2; ++i) {
      double y = double(i) / NY;
      if (i <= 0) {  // y -> 0 (x -> infinity): the limits, extended smoothly by the series in y
        // sqrt(2 pi x) I_nu e(x) = 1 - (mu - 1) y / (8 X1) + ...; take a few series terms at y (may be < 0)
        for (int nu = 0; nu <= 1; ++nu) {
          const double mu = 4.0 * nu * nu;
          double term = 1.0, sum = 1.0;
          for (int k = 1; k < 12; ++k) {
            term *= -(mu - (2.0 * k - 1) * (2.0 * k - 1)) * y / (k * 8.0 * X1);
            sum += term;
          }
          (nu == 0 ? b0 : b1).push_back(sum);
        }
        continue;
      }
      const double x = X1 / y;
      const double sq = std::sqrt(2.0 * M_PI * x);
      b0.push_back(sq * bessel_ie(0, x));
      b1.push_back(sq * bessel_ie(1, x));
    }
  }
  static inline void lagrange(double t, double w[4]) {  // nodes -1, 0, 1, 2; t in [0, 1)
    const double tm1 = t - 1.0, tm2 = t - 2.0, tp1 = t + 1.0;
    w[0] = -t * tm1 * tm2 / 6.0;
    w[1] = tp1 * tm1 * tm2 / 2.0;
    w[2] = -tp1 * t * tm2 / 2.0;
    w[3] = tp1 * t * tm1 / 6.0;
  }
  // (I0e(x), I1e(x), I1e(x)/x) for x >= 0
  inline void eval(double x, double& i0, double& i1, double& i1x) const {
    double w[4];
    if (x < X1) {
      const double u = x * (NX / X1);
      int k = static_cast<int>(u);
      if (k > NX - 1) k = NX - 1;
      lagrange(u - k, w);
      const int o = k;  // entry index of node k-1 (arrays start at node -1)
      i0 = w[0] * a0[o] + w[1] * a0[o + 1] + w[2] * a0[o + 2] + w[3] * a0[o + 3];
      i1 = w[0] * a1[o] + w[1] * a1[o + 1] + w[2] * a1[o + 2] + w[3] * a1[o + 3];
      i1x = w[0] * a2[o] + w[1] * a2[o + 1] + w[2] * a2[o + 2] + w[3] * a2[o + 3];
    } else {
      const double y = X1 / x;
      const double u = y * NY;
      int k = static_cast<int>(u);
      if (k > NY - 1) k = NY - 1;
      lagrange(u - k, w);
      const int o = k;
      const double inv = 1.0 / std::sqrt(2.0 * M_PI * x);
      i0 = inv * (w[0] * b0[o] + w[1] * b0[o + 1] + w[2] * b0[o + 2] + w[3] * b0[o + 3]);
      i1 = inv * (w[0] * b1[o] + w[1] * b1[o + 1] + w[2] * b1[o + 2] + w[3] * b1[o + 3]);
      i1x = i1 / x;
    }
  }
};

const BesselTable& bessel_table() {
  static const BesselTable t;
  return t;
}

// o[c * cstride + l] += sum_j coef[c * np + j] H[j * nl + l], c = 0..8, l = 0..nl-1: the innermost loop of the
// ring method (contiguous in l, branch-free, vectorised; one variant per instruction set, see numerics.hpp).
CG_INLINE void accumulate_row_impl(double* o0, size_t cstride, const double* coef, const double* Hd, int np,
                                   long nl) {
  for (int c = 0; c < 9; ++c) {
    double* o = o0 + size_t(c) * cstride;
    const double* cf = coef + size_t(c) * np;
    int j = 0;
    for (; j + 4 <= np; j += 4) {
      const double c0 = cf[j], c1 = cf[j + 1], c2 = cf[j + 2], c3 = cf[j + 3];
      const double *h0 = Hd + j * nl, *h1 = h0 + nl, *h2 = h1 + nl, *h3 = h2 + nl;
#pragma omp simd
      for (long l = 0; l < nl; ++l) o[l] += c0 * h0[l] + c1 * h1[l] + c2 * h2[l] + c3 * h3[l];
    }
    if (np - j == 3) {
      const double c0 = cf[j], c1 = cf[j + 1], c2 = cf[j + 2];
      const double *h0 = Hd + j * nl, *h1 = h0 + nl, *h2 = h1 + nl;
#pragma omp simd
      for (long l = 0; l < nl; ++l) o[l] += c0 * h0[l] + c1 * h1[l] + c2 * h2[l];
    } else if (np - j == 2) {
      const double c0 = cf[j], c1 = cf[j + 1];
      const double *h0 = Hd + j * nl, *h1 = h0 + nl;
#pragma omp simd
      for (long l = 0; l < nl; ++l) o[l] += c0 * h0[l] + c1 * h1[l];
    } else if (np - j == 1) {
      const double c0 = cf[j];
      const double* h0 = Hd + j * nl;
#pragma omp simd
      for (long l = 0; l < nl; ++l) o[l] += c0 * h0[l];
    }
  }
}
CG_ISA_VARIANTS(void, accumulate_row,
                (double* o0, size_t cstride, const double* coef, const double* Hd, int np, long nl),
                (o0, cstride, coef, Hd, np, nl))

}  // namespace

void bessel_ie_table(size_t n, const double* x, double* out) {
  const BesselTable& T = bessel_table();
  for (size_t i = 0; i < n; ++i) T.eval(x[i], out[3 * i], out[3 * i + 1], out[3 * i + 2]);
}

int ring_points(double len, double w, double points_per_width) {
  return std::min(64, std::max(2, static_cast<int>(std::ceil(points_per_width * len / w)) + 2));
}

void deposit_segments_rz_ring(const RZGrid& g, double w, size_t nseg, const double* a, const double* b,
                              const double* ten, double* out_t, double window, double points_per_width,
                              int nthreads) {
  if (!(w > 0) || !(window > 0) || !(points_per_width > 0)) throw std::invalid_argument("bad ring parameters");
  const int nthr = nthreads > 0 ? nthreads : omp_get_max_threads();
  const BesselTable& BT = bessel_table();
  const int maxp = 64;
  std::vector<std::vector<double>> sx, sw;
  unit_gauss_rules(maxp, sx, sw);
  const double norm = std::pow(2.0 * M_PI * w * w, -1.5);
  const double inv2w2 = 0.5 / (w * w);
  const double invw2 = 1.0 / (w * w);
  const double Rw = window * w;
  const size_t nodes = g.nodes();
  const long nr = g.nr, nz = g.nz;
  std::vector<std::vector<double>> bufs(nthr);
  const long NS = static_cast<long>(nseg);
  const auto accumulate_row = accumulate_row_for(active_isa());
#pragma omp parallel num_threads(nthr)
  {
    const int tid = omp_get_thread_num();
    bufs[tid].assign(9 * nodes, 0.0);  // component-major: (9, nr, nz)
    double* buf = bufs[tid].data();
    std::vector<double> H, Er, coef, pr, pz, tl;
#pragma omp for schedule(static)
    for (long s = 0; s < NS; ++s) {
      const double* A = a + 3 * s;
      const double* Bp = b + 3 * s;
      const double* T = ten + 9 * s;
      bool bad = !(finite3(A) && finite3(Bp));
      for (int c = 0; c < 9; ++c)
        if (!std::isfinite(T[c])) bad = true;
      if (bad) continue;
      const double e[3] = {Bp[0] - A[0], Bp[1] - A[1], Bp[2] - A[2]};
      const double len = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
      const int np = ring_points(len, w, points_per_width);
      pr.resize(np);
      pz.resize(np);
      tl.resize(9 * np);
      double rmin = 1e300, rmax = -1e300, zmin = 1e300, zmax = -1e300;
      for (int j = 0; j < np; ++j) {
        const double t = sx[np][j];
        const double x = A[0] + t * e[0], y = A[1] + t * e[1], z = A[2] + t * e[2];
        const double r = std::hypot(x, y);
        double ca = 1.0, sa = 0.0;
        if (r > 0.0) {
          ca = x / r;
          sa = y / r;
        }
        pr[j] = r;
        pz[j] = z;
        rmin = std::min(rmin, r);
        rmax = std::max(rmax, r);
        zmin = std::min(zmin, z);
        zmax = std::max(zmax, z);
        // local-frame tensor R T R^T, R = [[ca, sa, 0], [-sa, ca, 0], [0, 0, 1]], times weight and norm
        const double sc = sw[np][j] * norm;
        const double r0[3] = {ca, sa, 0.0}, r1[3] = {-sa, ca, 0.0}, r2[3] = {0.0, 0.0, 1.0};
        const double* R[3] = {r0, r1, r2};
        for (int p = 0; p < 3; ++p) {
          double RT[3];
          for (int v = 0; v < 3; ++v) RT[v] = R[p][0] * T[v] + R[p][1] * T[3 + v] + R[p][2] * T[6 + v];
          for (int q = 0; q < 3; ++q) tl[9 * j + 3 * p + q] = sc * (RT[0] * R[q][0] + RT[1] * R[q][1] + RT[2] * R[q][2]);
        }
      }
      long k0 = static_cast<long>(std::ceil((rmin - Rw) / g.dr - 0.5));
      long k1 = static_cast<long>(std::floor((rmax + Rw) / g.dr - 0.5));
      long l0 = static_cast<long>(std::ceil((zmin - Rw - g.zlo) / g.dz - 0.5));
      long l1 = static_cast<long>(std::floor((zmax + Rw - g.zlo) / g.dz - 0.5));
      k0 = std::max(k0, 0L);
      k1 = std::min(k1, nr - 1);
      l0 = std::max(l0, 0L);
      l1 = std::min(l1, nz - 1);
      if (k1 < k0 || l1 < l0) continue;
      const long nk = k1 - k0 + 1, nl = l1 - l0 + 1;
      H.resize(size_t(np) * nl);
      Er.resize(size_t(np) * nk);
      coef.resize(size_t(9) * np);
      for (int j = 0; j < np; ++j) {
        gauss_row(g.zlo + (l0 + 0.5) * g.dz - pz[j], g.dz, inv2w2, nl, H.data() + size_t(j) * nl);
        gauss_row((k0 + 0.5) * g.dr - pr[j], g.dr, inv2w2, nk, Er.data() + size_t(j) * nk);
      }
      for (long kk = 0; kk < nk; ++kk) {
        const double r = (k0 + kk + 0.5) * g.dr;
        for (int j = 0; j < np; ++j) {
          const double E = Er[size_t(j) * nk + kk];
          double i0, i1, i1x;
          BT.eval(r * pr[j] * invw2, i0, i1, i1x);
          const double M0 = E * i0, M1 = E * i1, S2 = E * i1x, M2 = M0 - S2;
          const double* t = tl.data() + 9 * j;
          double* cf = coef.data();
          cf[0 * np + j] = M2 * t[0] + S2 * t[4];
          cf[1 * np + j] = M2 * t[1] - S2 * t[3];
          cf[2 * np + j] = M1 * t[2];
          cf[3 * np + j] = M2 * t[3] - S2 * t[1];
          cf[4 * np + j] = S2 * t[0] + M2 * t[4];
          cf[5 * np + j] = M1 * t[5];
          cf[6 * np + j] = M1 * t[6];
          cf[7 * np + j] = M1 * t[7];
          cf[8 * np + j] = M0 * t[8];
        }
        accumulate_row(buf + size_t(k0 + kk) * nz + l0, size_t(nr) * size_t(nz), coef.data(), H.data(), np, nl);
      }
    }
  }
  reduce_transposed(bufs, 0, 9, nodes, out_t, nthr);  // out_t[node, 9] += buf[c, node] in thread order
}

}  // namespace cg
