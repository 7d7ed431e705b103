// Contact geometry of spherocylinders: segment-segment closest points and segment-circle (orifice
// rim) distance.  Header-only, no dependencies.  Walls (plane, cylinder) use the segment end points
// directly (vertex-face contacts, see engine.cpp).
//
// Conventions: a segment is P(s) = P0 + s u, s in [0, 1] (u = P1 - P0, may be zero: sphere).
//
// Contact-point choice for two segments ("flat-region midpoint"): with g(s) the squared distance of
// P(s) to the other segment (convex) and f_min = sqrt(min g), the contact point is the midpoint of
//   S = { s : g(s) <= (f_min + tol)^2 }   (tol = a tiny absolute length, default 1e-9 (r_i + r_j)).
// For non-parallel segments this is the closest point (exactly, whenever S is symmetric about it,
// otherwise within tol); for parallel overlapping segments it is the midpoint of the overlap
// interval (widened by at most sqrt(2 f tol) at a clamped end); in between it moves continuously.
// The engine takes the overlap from the exact minimal distance and only the location and the normal
// from the chosen points.
#pragma once
#include <algorithm>
#include <cmath>
#include <limits>

#include "vec3.hpp"

namespace refstep {

// ---------------------------------------------------------------------------------------------
// Segment-segment
// ---------------------------------------------------------------------------------------------

// Fast exact squared distance between two segments (Ericson, Real-Time Collision Detection 5.1.9);
// the closest-point choice is arbitrary for parallel segments, only the distance is used.
// a = |u|^2, e = |v|^2 given (the engine keeps them per grain).
inline double seg_seg_dist2_fast(const Vec3& P0, const Vec3& u, const Vec3& Q0, const Vec3& v, double a, double e,
                                 double& s_out, double& t_out) {
  Vec3 r = P0 - Q0;
  double f = dot(v, r);
  double s, t;
  if (a <= 0.0 && e <= 0.0) {
    s = t = 0.0;
  } else if (a <= 0.0) {
    s = 0.0;
    t = clamp01(f / e);
  } else {
    double c = dot(u, r);
    if (e <= 0.0) {
      t = 0.0;
      s = clamp01(-c / a);
    } else {
      double b = dot(u, v);
      double denom = a * e - b * b;
      s = denom > 0.0 ? clamp01((b * f - c * e) / denom) : 0.0;
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = clamp01(-c / a);
      } else if (t > 1.0) {
        t = 1.0;
        s = clamp01((b - c) / a);
      }
    }
  }
  Vec3 d = (P0 + s * u) - (Q0 + t * v);
  s_out = s;
  t_out = t;
  return dot(d, d);
}

inline double seg_seg_dist2_fast(const Vec3& P0, const Vec3& u, const Vec3& Q0, const Vec3& v, double& s_out,
                                 double& t_out) {
  return seg_seg_dist2_fast(P0, u, Q0, v, dot(u, u), dot(v, v), s_out, t_out);
}

inline double seg_seg_dist2_fast(const Vec3& P0, const Vec3& u, const Vec3& Q0, const Vec3& v) {
  double s, t;
  return seg_seg_dist2_fast(P0, u, Q0, v, s, t);
}

namespace detail {
// {h : A h^2 + B h + C <= 0} for A >= 0, C <= 0 (an interval containing 0): [lo, hi].
inline void quad_sublevel(double A, double B, double C, double& lo, double& hi) {
  const double inf = std::numeric_limits<double>::infinity();
  if (A <= 0.0 && B == 0.0) {
    lo = -inf;
    hi = inf;
    return;
  }
  double disc = B * B - 4.0 * A * C;
  if (disc < 0.0) disc = 0.0;
  double sq = std::sqrt(disc);
  double q = -0.5 * (B + std::copysign(sq, B));
  double h1, h2;
  if (q == 0.0) {  // B == 0 and C == 0 (A > 0): only h = 0
    lo = hi = 0.0;
    return;
  }
  h1 = (A > 0.0) ? q / A : std::copysign(inf, q);
  h2 = C / q;
  lo = std::min(h1, h2);
  hi = std::max(h1, h2);
  if (lo > 0.0) lo = 0.0;  // round-off guards: 0 is always inside
  if (hi < 0.0) hi = 0.0;
}
}  // namespace detail

// Contact parameters (s, t) of two segments by the flat-region-midpoint rule (see top of file).
// g(s) = min_t |P(s) - Q(t)|^2 is convex and piecewise quadratic (t clamped to 0, free, clamped to
// 1), so the sublevel interval is found in closed form, piece by piece.
inline void seg_seg_contact(const Vec3& P0, const Vec3& u, const Vec3& Q0, const Vec3& v, double tol,
                            double& s_out, double& t_out) {
  const Vec3 w0 = P0 - Q0;
  const double vv = dot(v, v);
  double alpha = 0.0, beta = 0.0;
  if (vv > 0.0) {
    alpha = dot(w0, v) / vv;
    beta = dot(u, v) / vv;
  }
  // pieces of [0,1] in s: kind 0 (t clamped at 0), 1 (t clamped at 1), 2 (t free)
  double bp[4];
  int nb = 0;
  bp[nb++] = 0.0;
  if (vv > 0.0 && beta != 0.0) {
    double s0 = -alpha / beta, s1 = (1.0 - alpha) / beta;
    if (s0 > s1) std::swap(s0, s1);
    if (s0 > 0.0 && s0 < 1.0) bp[nb++] = s0;
    if (s1 > 0.0 && s1 < 1.0 && s1 > bp[nb - 1]) bp[nb++] = s1;
  }
  bp[nb++] = 1.0;
  const int np = nb - 1;
  const Vec3 uperp = u - beta * v, wperp = w0 - alpha * v, w1 = w0 - v;
  Vec3 wb[3], up[3];
  double a[3], b[3], sm[3], gm[3];
  double gmin = std::numeric_limits<double>::infinity();
  for (int k = 0; k < np; ++k) {
    a[k] = bp[k];
    b[k] = bp[k + 1];
    double mid = 0.5 * (a[k] + b[k]);
    double tm = (vv > 0.0) ? alpha + beta * mid : 0.0;
    if (vv <= 0.0 || tm <= 0.0) {
      wb[k] = w0;
      up[k] = u;
    } else if (tm >= 1.0) {
      wb[k] = w1;
      up[k] = u;
    } else {
      wb[k] = wperp;
      up[k] = uperp;
    }
    double A = dot(up[k], up[k]);
    double s = a[k];
    if (A > 0.0) s = std::min(b[k], std::max(a[k], -dot(wb[k], up[k]) / A));
    Vec3 w = wb[k] + s * up[k];
    sm[k] = s;
    gm[k] = dot(w, w);
    gmin = std::min(gmin, gm[k]);
  }
  const double fl = std::sqrt(gmin) + tol;
  const double level = fl * fl;
  double slo = 1.0, shi = 0.0;
  for (int k = 0; k < np; ++k) {
    if (gm[k] > level) continue;
    Vec3 w = wb[k] + sm[k] * up[k];
    double lo, hi;
    detail::quad_sublevel(dot(up[k], up[k]), 2.0 * dot(w, up[k]), gm[k] - level, lo, hi);
    slo = std::min(slo, std::max(a[k], sm[k] + lo));
    shi = std::max(shi, std::min(b[k], sm[k] + hi));
  }
  if (slo > shi) slo = shi = sm[0];  // cannot happen (gmin piece always qualifies); guard
  s_out = 0.5 * (slo + shi);
  t_out = (vv > 0.0) ? clamp01(alpha + beta * s_out) : 0.0;
}

// Same contact parameters, given the (unique) closest points (se, te) and squared distance d2 of
// seg_seg_dist2_fast: when the tol-sublevel interval around the closest point is symmetric (it
// stays inside one quadratic piece and inside [0, 1]) its midpoint IS the closest point, which is
// returned directly; otherwise (near-parallel, flat or clipped cases) the general routine runs.
// If the closest point is at an end of segment i, the interval is measured along segment j instead
// (the general routine measures along i; the two differ by less than tol in position).
// uu = |u|^2, vv = |v|^2 given (the engine keeps them per grain).
inline void seg_seg_contact_fast(const Vec3& P0, const Vec3& u, const Vec3& Q0, const Vec3& v, double uu, double vv,
                                 double tol, double se, double te, double d2, double& s_out, double& t_out) {
  if (uu > 0.0 && vv > 0.0) {
    const double f = std::sqrt(d2);
    const double rise = tol * (2.0 * f + tol);  // (f + tol)^2 - f^2
    const double uv = dot(u, v);
    const Vec3 c = cross(u, v);
    const double cc = dot(c, c);
    const bool s_in = se > 0.0 && se < 1.0, t_in = te > 0.0 && te < 1.0;
    if (s_in) {
      // along i: piece "t free" (curvature |u x v|^2/|v|^2) or "t clamped" (curvature |u|^2)
      const double A = t_in ? cc / vv : uu;
      if (A > 0.0) {
        const double hw = std::sqrt(rise / A), beta = uv / vv;
        if (se - hw > 0.0 && se + hw < 1.0) {
          bool ok;
          if (t_in) {
            ok = te - std::fabs(beta) * hw > 0.0 && te + std::fabs(beta) * hw < 1.0;
          } else {
            const double tu = (dot(P0 + se * u - Q0, v)) / vv;  // unclamped t at se
            ok = (te == 0.0) ? tu + std::fabs(beta) * hw <= 0.0 : tu - std::fabs(beta) * hw >= 1.0;
          }
          if (ok) {
            s_out = se;
            t_out = te;
            return;
          }
        }
      }
    } else if (t_in) {
      // closest point at an end of i, inside j: measure along j (piece "s clamped": curvature |v|^2)
      const double hw = std::sqrt(rise / vv), alpha = uv / uu;
      if (te - hw > 0.0 && te + hw < 1.0) {
        const double su = dot(Q0 + te * v - P0, u) / uu;  // unclamped s at te
        bool ok = (se == 0.0) ? su + std::fabs(alpha) * hw <= 0.0 : su - std::fabs(alpha) * hw >= 1.0;
        if (ok) {
          s_out = se;
          t_out = te;
          return;
        }
      }
    }
  }
  seg_seg_contact(P0, u, Q0, v, tol, s_out, t_out);
}

inline void seg_seg_contact_fast(const Vec3& P0, const Vec3& u, const Vec3& Q0, const Vec3& v, double tol,
                                 double se, double te, double d2, double& s_out, double& t_out) {
  seg_seg_contact_fast(P0, u, Q0, v, dot(u, u), dot(v, v), tol, se, te, d2, s_out, t_out);
}

// Unit vector perpendicular to a (|a| > 0), deterministic.
inline Vec3 any_perpendicular(const Vec3& a) {
  Vec3 e = (std::fabs(a.x) < 0.9 * norm(a)) ? Vec3{1.0, 0.0, 0.0} : Vec3{0.0, 1.0, 0.0};
  Vec3 p = cross(a, e);
  return (1.0 / norm(p)) * p;
}

// Normal for a degenerate (zero-distance) contact of segments i and j; points "from j to i".
inline Vec3 degenerate_normal(const Vec3& u, const Vec3& v, const Vec3& ci, const Vec3& cj) {
  Vec3 c = cross(u, v);
  double cc = dot(c, c), uu = dot(u, u), vv = dot(v, v);
  Vec3 dc = ci - cj;
  if (cc > 1e-24 * uu * vv && cc > 0.0) {
    Vec3 n = (1.0 / std::sqrt(cc)) * c;
    return dot(n, dc) < 0.0 ? -n : n;
  }
  Vec3 ax = uu >= vv ? u : v;
  if (dot(ax, ax) > 0.0) {
    Vec3 perp = dc - (dot(dc, ax) / dot(ax, ax)) * ax;
    if (dot(perp, perp) > 1e-28 * dot(dc, dc) && dot(perp, perp) > 0.0) return (1.0 / norm(perp)) * perp;
    if (dot(dc, dc) > 0.0 && dot(perp, perp) == 0.0 && std::fabs(dot(dc, ax)) > 0.0) {
      // collinear: push apart along the axis
      Vec3 n = (1.0 / norm(ax)) * ax;
      return dot(n, dc) < 0.0 ? -n : n;
    }
    return any_perpendicular(ax);
  }
  if (dot(dc, dc) > 0.0) return (1.0 / norm(dc)) * dc;
  return {0.0, 0.0, 1.0};
}

// ---------------------------------------------------------------------------------------------
// Walls
// ---------------------------------------------------------------------------------------------

// Walls use vertex-face contacts (each segment end, i.e. each end sphere, against the face: exact for
// the plane and for the concave inside of the cylinder, whose closest points to a segment are always
// at its ends) plus one edge-rim contact for the orifice rim (below).

// Squared distance of a point to the annulus A = {z = 0, x^2 + y^2 >= Ro^2} (plate with its rim).
inline double annulus_dist2(const Vec3& p, double Ro) {
  double rho = std::sqrt(p.x * p.x + p.y * p.y);
  double e = Ro - rho;
  return p.z * p.z + (e > 0.0 ? e * e : 0.0);
}

// Closest point of the rim circle {z = 0, rho = Ro} to p.
inline Vec3 circle_closest(const Vec3& p, double Ro) {
  double rho = std::sqrt(p.x * p.x + p.y * p.y);
  if (rho > 1e-14 * Ro) return {Ro * p.x / rho, Ro * p.y / rho, 0.0};
  return {Ro, 0.0, 0.0};  // on the axis: every rim point is equidistant; deterministic choice
}

// Distance from a segment to the circle {z = 0, rho = Ro} (the orifice rim).  The squared distance
// h(s) = z(s)^2 + (rho(s) - Ro)^2 has no closed-form minimiser and up to two local minima: 65 samples
// locate the best bracket, golden-section search refines it to |ds| < 1e-15 (no derivatives: rho is
// not differentiable on the axis).  s_out: minimiser.  [s_lo, s_hi]: the part of the segment searched.
inline double seg_circle_distance(const Vec3& P0, const Vec3& u, double Ro, double& s_out, double s_lo = 0.0,
                                  double s_hi = 1.0) {
  auto f2 = [&](double s) {
    Vec3 p = P0 + s * u;
    double e = std::sqrt(p.x * p.x + p.y * p.y) - Ro;
    return p.z * p.z + e * e;
  };
  const int K = 65;
  const double w = s_hi - s_lo;
  auto at = [&](int k) { return k == K - 1 ? s_hi : s_lo + w * double(k) / (K - 1); };
  int kmin = 0;
  double fbest = f2(s_lo);
  for (int k = 1; k < K; ++k) {
    double f = f2(at(k));
    if (f < fbest) { fbest = f; kmin = k; }
  }
  double sbest = at(kmin);
  double lo = at(std::max(kmin - 1, 0)), hi = at(std::min(kmin + 1, K - 1));
  const double gr = 0.6180339887498949;
  double x1 = hi - gr * (hi - lo), x2 = lo + gr * (hi - lo);
  double f1 = f2(x1), fx2 = f2(x2);
  for (int it = 0; it < 80 && hi - lo > 1e-15 * std::max(w, 1e-300); ++it) {
    if (f1 <= fx2) {
      hi = x2; x2 = x1; fx2 = f1;
      x1 = hi - gr * (hi - lo); f1 = f2(x1);
    } else {
      lo = x1; x1 = x2; f1 = fx2;
      x2 = lo + gr * (hi - lo); fx2 = f2(x2);
    }
  }
  double sc = 0.5 * (lo + hi), fc = f2(sc);
  if (fc < fbest) { fbest = fc; sbest = sc; }
  s_out = sbest;
  return std::sqrt(fbest);
}

// A sphero-segment's contacts with the orifice rim (circle {z = 0, rho = Ro}).  Segment P0 + s u, s in
// [0, 1], of length l, sphero-radius r.  rho(s) is convex along the segment: it is split at its minimiser
// sm, and each side gets at most one contact (out[0]: s <= sm, out[1]: s >= sm), at the side's closest
// point to the circle if that lies over the hole (an end exactly as the engine's face test decides —
// rho < Ro —, an inner point within the minimiser's precision: a rod lying flat over the edge has
// rho = Ro) and is not sm itself (then the other side's is the contact).  Two contacts are two only while
// the segment between them is out of contact: side weights a_h = (d(sm) - d_h)/(r - d_h) in [0, 1],
// w_h = a_h / (a_0 + a_1 - a_0 a_1), keep the total force continuous when a minimum meets sm (w -> 0 for
// it, 1 for the other), when both meet it (w_0 + w_1 -> 1) and when sm leaves contact (both 1).
struct RimContact {
  bool on = false;
  double s = 0.0, delta = 0.0, weight = 1.0;  // segment parameter, overlap r - distance, force weight
  Vec3 n{0.0, 0.0, 0.0}, c{0.0, 0.0, 0.0};    // normal (rim towards segment), contact point
};

inline void rim_contacts(const Vec3& P0, const Vec3& u, double l, double r, double Ro, RimContact out[2]) {
  out[0].on = out[1].on = false;  // (the other fields are read only while on: no zeroing per call)
  const Vec3 P1 = P0 + u;
  if ((P0.z >= r && P1.z >= r) || (P0.z <= -r && P1.z <= -r)) return;
  const double a2 = u.x * u.x + u.y * u.y;
  const double sm = a2 > 0.0 ? clamp01(-(P0.x * u.x + P0.y * u.y) / a2) : 0.0;
  const double mx = P0.x + sm * u.x, my = P0.y + sm * u.y;
  const double rhomax = std::max(std::sqrt(P0.x * P0.x + P0.y * P0.y), std::sqrt(P1.x * P1.x + P1.y * P1.y));
  if (!(std::sqrt(mx * mx + my * my) < Ro + r && rhomax > Ro - r)) return;
  const double lo[2] = {0.0, sm}, hi[2] = {sm, 1.0};
  double sh[2] = {0.0, 0.0}, dh[2] = {0.0, 0.0};
  bool has[2] = {sm > 0.0, sm < 1.0};
  for (int h = 0; h < 2; ++h)
    if (has[h]) dh[h] = seg_circle_distance(P0, u, Ro, sh[h], lo[h], hi[h]);
  const double tol = 1e-9;
  if (has[0] && has[1]) {
    if (sh[0] >= sm - tol) has[0] = false;  // (both on sm: one contact, kept on side 1)
    else if (sh[1] <= sm + tol) has[1] = false;
  }
  for (int h = 0; h < 2; ++h) {
    if (!has[h]) continue;
    const Vec3 p = P0 + sh[h] * u;
    const double delta = r - dh[h], rho = std::sqrt(p.x * p.x + p.y * p.y);
    const bool at_end = std::min(sh[h], 1.0 - sh[h]) * l <= 1e-9 * r;
    if (!(delta > 0.0) || (at_end ? rho >= Ro : rho > Ro + 1e-6 * r)) continue;
    const Vec3 q = circle_closest(p, Ro);
    const Vec3 n = dh[h] > 1e-14 * r ? (1.0 / dh[h]) * (p - q) : Vec3{0.0, 0.0, p.z >= 0.0 ? 1.0 : -1.0};
    out[h] = {true, sh[h], delta, 1.0, n, 0.5 * (q + p - r * n)};
  }
  if (out[0].on && out[1].on) {
    const Vec3 ps = P0 + sm * u;
    const double es = std::sqrt(ps.x * ps.x + ps.y * ps.y) - Ro;
    const double dsm = std::sqrt(ps.z * ps.z + es * es);
    double a[2];
    for (int h = 0; h < 2; ++h) a[h] = std::min(1.0, std::max(0.0, (dsm - dh[h]) / out[h].delta));
    const double w = a[0] + a[1] - a[0] * a[1];
    for (int h = 0; h < 2; ++h) out[h].weight = w > 0.0 ? a[h] / w : 0.5;
  }
}

}  // namespace refstep
