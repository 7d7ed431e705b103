// cg native core: deposition of particle and contact data onto grids (no Python dependency).
//
// Conventions
//  * Arrays are C-contiguous, row-major, float64.
//  * CartGrid: cell-centred nodes x_k = lo + (k + 1/2) h, k = 0..n-1, field arrays (nx, ny, nz, ncomp).
//    Periodic axes wrap node indices (images are summed); non-periodic axes drop what falls outside.
//  * RZGrid: cell-centred nodes r_k = (k + 1/2) dr, z_l = zlo + (l + 1/2) dz; arrays (nr, nz, ncomp).
//    Values are exact azimuthal averages (1/2pi) int phi(x(r, theta, z) - x_i) dtheta of the 3D kernel
//    (Gauss-Legendre over the exactly clipped theta range).  Vectors and tensors are given in
//    Cartesian components and returned in cylindrical components (r, theta, z) of the node's frame.
//  * Parallelism: OpenMP over particles (static schedule) with one accumulation buffer per thread (on
//    Cartesian grids thread 0 adds into the output itself), reduced in thread order; on (r, z) grids the
//    particles are visited in the order of a stable sort by grid cell (cache locality).  Results are
//    deterministic for a fixed thread count.
//  * Hot loops have AVX-512, AVX2/FMA and baseline x86-64 variants, picked at run time (see numerics.hpp).
//  * Cartesian grids: the items are visited in the order of a stable counting sort by spatial bin (~r_c),
//    x-major, so that consecutive items deposit into the same few kB of the buffers.
#pragma once
#include <cstddef>
#include <vector>

#include "kernel.hpp"

namespace cg {

struct CartGrid {
  double lo[3];
  double h[3];
  long n[3];
  bool periodic[3];
  size_t nodes() const { return size_t(n[0]) * size_t(n[1]) * size_t(n[2]); }
};

struct RZGrid {
  double dr;
  double zlo;
  double dz;
  long nr;
  long nz;
  size_t nodes() const { return size_t(nr) * size_t(nz); }
};

// out[node, c] += q[i, c] phi(x_node - x_i); if grad != nullptr also grad[node, c, d] += q[i, c] d_d phi.
void deposit_points_cart(const CartGrid& g, const Kernel& k, size_t n, const double* pos, size_t nq,
                         const double* q, double* out, double* grad, int nthreads);

// Centred kinetic tensor: out[node, 6] += m_i (v_i - V(node)) (v_i - V(node)) phi, components
// (xx, yy, zz, xy, xz, yz).  V: (nodes, 3).
void deposit_kinetic_cart(const CartGrid& g, const Kernel& k, size_t n, const double* pos,
                          const double* vel, const double* mass, const double* V, double* out,
                          int nthreads);

// Segments a_s -> b_s: out[node, c] += q[s, c] psi_s(x_node), psi = int_0^1 phi(x - a - t (b - a)) dt.
void deposit_segments_cart(const CartGrid& g, const Kernel& k, size_t ns, const double* a,
                           const double* b, size_t nq, const double* q, double* out, int nthreads);

// psi at arbitrary points (for tests): out[p] = psi(x_p; a, b)
void psi_points(const Kernel& k, const double* a, const double* b, size_t np, const double* x, double* out);

// Axisymmetric deposition of points with ns scalars, nv vectors (Cartesian, 3 each) and nt tensors
// (Cartesian, 9 each, row-major). Outputs: out_s (nodes, ns), out_v (nodes, nv, 3) in (r, theta, z),
// out_t (nodes, nt, 9) in (r, theta, z) row-major.  Any of them may be null if its count is 0.
void deposit_points_rz(const RZGrid& g, const Kernel& k, size_t n, const double* pos, size_t ns,
                       const double* sc, size_t nv, const double* vec, size_t nt, const double* ten,
                       double* out_s, double* out_v, double* out_t, int ntheta, int nthreads);

// Axisymmetric deposition of segment tensors: out_t[node, c, 9] += (azimuthal average of) ten[s, c] psi_s,
// with psi_s's line integral done by Gauss-Legendre in the segment parameter (npts per segment
// = max(2, ceil(points_per_width * |b - a| / w) + 1)); the totals (space integrals) are exact.
void deposit_segments_rz(const RZGrid& g, const Kernel& k, size_t nseg, const double* a, const double* b,
                         size_t nt, const double* ten, double* out_t, int ntheta,
                         double points_per_width, int nthreads);

// Axisymmetric deposition of segment tensors with the untruncated Gaussian of width w ("ring" method, see
// ring.cpp): out_t[node, 9] += azimuthal average of ten[s] * int_0^1 N e^{-|x - a - t (b - a)|^2/2w^2} dt,
// N = (2 pi w^2)^{-3/2}; Gauss-Legendre in t with ring_points(|b - a|, w, points_per_width) points, window
// +- window * w around the points in r and z.
void deposit_segments_rz_ring(const RZGrid& g, double w, size_t nseg, const double* a, const double* b,
                              const double* ten, double* out_t, double window, double points_per_width,
                              int nthreads);
int ring_points(double len, double w, double points_per_width);
// (I0e, I1e, I1e/x) at x (n, 3 out) from the interpolation table of the ring method (for tests).
void bessel_ie_table(size_t n, const double* x, double* out);

// Gauss-Legendre nodes and weights on [-1, 1].
void gauss_legendre(int n, std::vector<double>& x, std::vector<double>& w);
// Gauss-Legendre rules on [0, 1] for every order p = 1..maxp: x[p], w[p] (x[0], w[0] empty).
void unit_gauss_rules(int maxp, std::vector<std::vector<double>>& x, std::vector<std::vector<double>>& w);

int max_threads();

}  // namespace cg
