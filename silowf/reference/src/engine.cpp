#include "engine.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace refstep {

static constexpr double PI = 3.14159265358979323846;

void spherocylinder_inertia(double d, double L, double density, double& mass, double& ipar, double& iperp) {
  double r = 0.5 * d;
  double h = std::max(0.0, L - d);  // segment (cylinder) length
  double mc = density * PI * r * r * h;
  double mh = density * (2.0 / 3.0) * PI * r * r * r;  // one hemisphere
  mass = mc + 2.0 * mh;
  ipar = 0.5 * mc * r * r + 0.8 * mh * r * r;
  if (h == 0.0) {
    iperp = ipar;  // sphere: exactly 2/5 m r^2 both ways
  } else {
    // cylinder about its centre + each cap about the rod centre (parallel-axis term from the cap's
    // flat face: I_face = 2/5 m_h r^2, centre of mass 3r/8 from the face)
    iperp = mc * (0.25 * r * r + h * h / 12.0) + 2.0 * mh * (0.4 * r * r + 0.25 * h * h + 0.375 * h * r);
  }
}

const char* kernel_path() {
#if defined(__AVX512F__)
  return "scalar float64, compiled for AVX-512";
#elif defined(__AVX2__)
  return "scalar float64, compiled for AVX2";
#elif defined(__x86_64__)
  return "scalar float64, x86-64 baseline (SSE2)";
#else
  return "scalar float64";
#endif
}

namespace {

inline int max_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

inline Vec3 ld3(const std::vector<double>& a, int i) { return {a[3 * i], a[3 * i + 1], a[3 * i + 2]}; }
inline void st3(std::vector<double>& a, int i, const Vec3& v) {
  a[3 * i] = v.x;
  a[3 * i + 1] = v.y;
  a[3 * i + 2] = v.z;
}

// Linear spring-dashpot normal force + tangential spring with Coulomb cap (LIGGGHTS hooke/stiffness,
// tangential history; the cap as ContactModel says): returns the force on i; hist is the tangential
// spring (m, updated in place); energy = the contact's elastic energy (J).
inline Vec3 contact_law(ContactModel model, const Vec3& n, double delta, const Vec3& vrel, double meff,
                        double kn, double kt, double gn, double gt, double mu, double dt, double* hist,
                        double& energy) {
  double vn = dot(vrel, n);
  Vec3 vt = vrel - vn * n;
  double Fn = kn * delta - meff * gn * vn;
  Vec3 h{hist[0], hist[1], hist[2]};
  h = h - dot(h, n) * n + dt * vt;  // project onto the current tangent plane, then integrate
  const Vec3 spring = -kt * h, damping = meff * gt * vt;
  const bool total_cap = model == ContactModel::TotalCap;
  const Vec3 capped = total_cap ? spring - damping : spring;  // the force the Coulomb cap bounds
  const double fs = norm(capped), fmax = mu * std::fabs(Fn);
  Vec3 Ft;
  if (fs > fmax) {  // sliding: |Ft| = mu |Fn| along the capped force; the spring follows it
    const double ratio = fmax / fs;
    Ft = ratio * capped;
    h = total_cap ? (-1.0 / kt) * (Ft + damping) : ratio * h;
  } else {
    Ft = spring - damping;
  }
  hist[0] = h.x;
  hist[1] = h.y;
  hist[2] = h.z;
  energy = 0.5 * kn * delta * delta + 0.5 * kt * dot(h, h);
  return Fn * n + Ft;
}

}  // namespace

Engine::Engine(const ContactParams& p, const Geometry& geo, int n, const double* x, const double* axis,
               const double* quat, const double* v, const double* omega, const double* d, const double* L,
               double density)
    : p_(p), geo_(geo), n_(n), n_total_(n) {
  if (n < 0) throw std::invalid_argument("n < 0");
  if (!(p.kt > 0.0)) throw std::invalid_argument("kt must be > 0 (the tangential spring)");
  if (p.model != ContactModel::SpringCap && p.model != ContactModel::TotalCap)
    throw std::invalid_argument("unknown contact model revision");
  x_.assign(x, x + 3 * n);
  v_.assign(3 * n, 0.0);
  if (v) v_.assign(v, v + 3 * n);
  q_.resize(4 * n);
  Lm_.assign(3 * n, 0.0);
  f_.assign(3 * n, 0.0);
  t_.assign(3 * n, 0.0);
  r_.resize(n);
  l_.resize(n);
  m_.resize(n);
  ipar_.resize(n);
  iperp_.resize(n);
  inv_m_.resize(n);
  inv_ipar_.resize(n);
  inv_iperp_.resize(n);
  id_.resize(n);
  for (int i = 0; i < n; ++i) {
    if (!(d[i] > 0.0) || !(L[i] >= d[i])) throw std::invalid_argument("need d > 0 and L >= d for every grain");
    r_[i] = 0.5 * d[i];
    l_[i] = L[i] - d[i];
    spherocylinder_inertia(d[i], L[i], density, m_[i], ipar_[i], iperp_[i]);
    inv_m_[i] = 1.0 / m_[i];
    inv_ipar_[i] = 1.0 / ipar_[i];
    inv_iperp_[i] = 1.0 / iperp_[i];
    id_[i] = i;
    Lmax_ = std::max(Lmax_, L[i]);
    Quat qi;
    if (quat) {
      qi = qnormalized({quat[4 * i], quat[4 * i + 1], quat[4 * i + 2], quat[4 * i + 3]});
    } else {
      Vec3 a{axis[3 * i], axis[3 * i + 1], axis[3 * i + 2]};
      double an = norm(a);
      if (!(an > 0.0)) throw std::invalid_argument("zero axis vector");
      a = (1.0 / an) * a;
      // rotation taking body x onto a
      double c = 1.0 + a.x;  // 1 + e_x . a
      if (c < 1e-12) {
        qi = {0.0, 0.0, 0.0, 1.0};
      } else {
        Vec3 cr = cross(Vec3{1.0, 0.0, 0.0}, a);
        qi = qnormalized({c, cr.x, cr.y, cr.z});
      }
    }
    q_[4 * i] = qi.w;
    q_[4 * i + 1] = qi.x;
    q_[4 * i + 2] = qi.y;
    q_[4 * i + 3] = qi.z;
  }
  by_id_.resize(n);
  std::iota(by_id_.begin(), by_id_.end(), 0);
  if (omega) set_omega(omega);
  whist_.assign(3 * NW * n, 0.0);
  wf_.assign(3 * NW * n, 0.0);
  wc_.assign(3 * NW * n, 0.0);
  wn_.assign(4 * NW * n, 0.0);
  we_.assign(NW * n, 0.0);
  wact_.assign(NW * n, 0);
  build_lists(true);
  compute_forces();
}

void Engine::set_velocities(const double* v) {
  for (int r = 0; r < n_; ++r) std::copy_n(v + 3 * r, 3, v_.begin() + 3 * by_id_[r]);
}

void Engine::set_omega(const double* w) {
  for (int r = 0; r < n_; ++r) {
    const int i = by_id_[r];
    Quat qi{q_[4 * i], q_[4 * i + 1], q_[4 * i + 2], q_[4 * i + 3]};
    Vec3 a = qaxis_x(qi);
    Vec3 om{w[3 * r], w[3 * r + 1], w[3 * r + 2]};
    Vec3 Li = iperp_[i] * om + ((ipar_[i] - iperp_[i]) * dot(om, a)) * a;
    st3(Lm_, i, Li);
  }
}

std::vector<double> Engine::axes() const {
  std::vector<double> a(3 * n_);
  for (int r = 0; r < n_; ++r) {
    const int i = by_id_[r];
    Quat qi{q_[4 * i], q_[4 * i + 1], q_[4 * i + 2], q_[4 * i + 3]};
    st3(a, r, qaxis_x(qi));
  }
  return a;
}

std::vector<double> Engine::omega() const {
  std::vector<double> w(3 * n_);
  for (int r = 0; r < n_; ++r) {
    const int i = by_id_[r];
    Quat qi{q_[4 * i], q_[4 * i + 1], q_[4 * i + 2], q_[4 * i + 3]};
    Vec3 a = qaxis_x(qi), Li = ld3(Lm_, i);
    Vec3 om = inv_iperp_[i] * Li + (dot(Li, a) * (inv_ipar_[i] - inv_iperp_[i])) * a;
    st3(w, r, om);
  }
  return w;
}

inline void Engine::set_hot(int i, const Vec3& a, const Vec3& om) {
  GrainHot& g = hot_[i];
  const double li = l_[i];
  g.x = ld3(x_, i);
  g.P = g.x - (0.5 * li) * a;
  g.u = li * a;
  g.v = ld3(v_, i);
  g.w = om;
  g.r = r_[i];
  g.l = li;
  g.m = m_[i];
  g.uu = dot(g.u, g.u);
}

void Engine::precompute_geometry() {
  axis_.resize(3 * n_);
  hot_.resize(n_);
#pragma omp parallel for schedule(static) if (n_ > 512)
  for (int i = 0; i < n_; ++i) {
    Quat qi{q_[4 * i], q_[4 * i + 1], q_[4 * i + 2], q_[4 * i + 3]};
    Vec3 a = qaxis_x(qi), Li = ld3(Lm_, i);
    Vec3 om = inv_iperp_[i] * Li + (dot(Li, a) * (inv_ipar_[i] - inv_iperp_[i])) * a;
    st3(axis_, i, a);
    set_hot(i, a, om);
  }
}

void Engine::build_lists(bool allow_removal) {
  ++n_rebuilds_;
  const int nold = n_;
  // ---- removal (compaction keeps the order); inv: new index -> index before this rebuild
  std::vector<int> inv;
  inv.reserve(nold);
  for (int i = 0; i < nold; ++i) {
    bool keep = !(allow_removal && geo_.has_removal && x_[3 * i + 2] < geo_.z_remove);
    if (keep) {
      inv.push_back(i);
    } else {
      ++n_removed_;
      removed_mass_ += m_[i];
    }
  }
  const int n = (int)inv.size();
  if (n != nold) {
    auto compact = [&](auto& a, int w) {
      for (int k = 0; k < n; ++k) {
        int o = inv[k];
        if (o != k)
          for (int c = 0; c < w; ++c) a[(size_t)w * k + c] = a[(size_t)w * o + c];
      }
      a.resize((size_t)w * n);
    };
    compact(x_, 3); compact(v_, 3); compact(q_, 4); compact(Lm_, 3); compact(f_, 3); compact(t_, 3);
    compact(r_, 1); compact(l_, 1); compact(m_, 1); compact(ipar_, 1); compact(iperp_, 1); compact(id_, 1);
    compact(inv_m_, 1); compact(inv_ipar_, 1); compact(inv_iperp_, 1);
    compact(whist_, 3 * NW); compact(wf_, 3 * NW); compact(wc_, 3 * NW); compact(wn_, 4 * NW);
    compact(we_, NW); compact(wact_, NW);
    n_ = n;
  }
  // ---- cell list
  std::vector<int> old_start = std::move(nl_start_), old_j = std::move(nl_j_);
  std::vector<double> old_hist = std::move(hist_);
  const double skin = p_.skin;
  double cs = Lmax_ + skin;
  if (!(cs > 0.0)) cs = 1.0;
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
  if (n > 0) {
    for (int c = 0; c < 3; ++c) lo[c] = hi[c] = x_[c];
    for (int i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c) {
        lo[c] = std::min(lo[c], x_[3 * i + c]);
        hi[c] = std::max(hi[c], x_[3 * i + c]);
      }
  }
  int64_t dims[3];
  const int64_t maxcells = 8 * (int64_t)n + 64;
  for (;;) {
    int64_t tot = 1;
    for (int c = 0; c < 3; ++c) {
      dims[c] = (int64_t)std::floor((hi[c] - lo[c]) / cs) + 1;
      tot *= dims[c];
    }
    if (tot <= maxcells) break;
    cs *= 1.5;
  }
  const int64_t ncell = dims[0] * dims[1] * dims[2];
  std::vector<int> cell_of(n), cstart(ncell + 1, 0), cgr(n);
  for (int i = 0; i < n; ++i) {
    int64_t ix[3];
    for (int c = 0; c < 3; ++c) ix[c] = std::min(dims[c] - 1, (int64_t)((x_[3 * i + c] - lo[c]) / cs));
    cell_of[i] = (int)((ix[2] * dims[1] + ix[1]) * dims[0] + ix[0]);
    cstart[cell_of[i] + 1]++;
  }
  for (int64_t c = 0; c < ncell; ++c) cstart[c + 1] += cstart[c];
  {
    std::vector<int> fill(cstart.begin(), cstart.end() - 1);
    for (int i = 0; i < n; ++i) cgr[fill[cell_of[i]]++] = i;
  }
  // ---- spatial order: renumber the grains cell by cell, so that neighbours in space are neighbours in
  // memory (the cost per grain-step stays flat up to 1e5 grains); public accessors return id order
  {
    auto gather = [&](auto& a, int w) {
      std::remove_reference_t<decltype(a)> b((size_t)w * n);
#pragma omp parallel for schedule(static) if (n > 4096)
      for (int k = 0; k < n; ++k)
        std::copy_n(a.begin() + (size_t)w * cgr[k], w, b.begin() + (size_t)w * k);
      a.swap(b);
    };
    gather(x_, 3); gather(v_, 3); gather(q_, 4); gather(Lm_, 3); gather(f_, 3); gather(t_, 3);
    gather(r_, 1); gather(l_, 1); gather(m_, 1); gather(ipar_, 1); gather(iperp_, 1); gather(id_, 1);
    gather(inv_m_, 1); gather(inv_ipar_, 1); gather(inv_iperp_, 1);
    gather(whist_, 3 * NW); gather(wf_, 3 * NW); gather(wc_, 3 * NW); gather(wn_, 4 * NW);
    gather(we_, NW); gather(wact_, NW);
    std::vector<int> inv2(n), cell2(n);
    for (int k = 0; k < n; ++k) {
      inv2[k] = inv[cgr[k]];
      cell2[k] = cell_of[cgr[k]];
    }
    inv.swap(inv2);
    cell_of.swap(cell2);
    for (int k = 0; k < n; ++k) cgr[k] = k;
  }
  std::vector<double> Ltip(n);
  for (int i = 0; i < n; ++i) Ltip[i] = l_[i] + 2.0 * r_[i];
  precompute_geometry();  // axes at the current orientations
  // a pair is listed if its segments are closer than r_i + r_j + skin (exact segment distance)
  auto scan = [&](int i, auto&& emit) {
    int64_t c = cell_of[i];
    int64_t cx = c % dims[0], cy = (c / dims[0]) % dims[1], cz = c / (dims[0] * dims[1]);
    const double xi = x_[3 * i], yi = x_[3 * i + 1], zi = x_[3 * i + 2];
    for (int64_t z = std::max<int64_t>(0, cz - 1); z <= std::min(dims[2] - 1, cz + 1); ++z)
      for (int64_t y = std::max<int64_t>(0, cy - 1); y <= std::min(dims[1] - 1, cy + 1); ++y)
        for (int64_t xx = std::max<int64_t>(0, cx - 1); xx <= std::min(dims[0] - 1, cx + 1); ++xx) {
          int64_t cc = (z * dims[1] + y) * dims[0] + xx;
          for (int k = cstart[cc]; k < cstart[cc + 1]; ++k) {
            int j = cgr[k];
            if (j <= i) continue;
            double dx = x_[3 * j] - xi, dy = x_[3 * j + 1] - yi, dz = x_[3 * j + 2] - zi;
            double cut = 0.5 * (Ltip[i] + Ltip[j]) + skin;
            if (dx * dx + dy * dy + dz * dz >= cut * cut) continue;
            const double rr = r_[i] + r_[j] + skin;
            const Vec3 ai = ld3(axis_, i), aj = ld3(axis_, j);
            const Vec3 Pi = Vec3{xi, yi, zi} - (0.5 * l_[i]) * ai, Pj = ld3(x_, j) - (0.5 * l_[j]) * aj;
            if (seg_seg_dist2_fast(Pi, l_[i] * ai, Pj, l_[j] * aj) < rr * rr) emit(j);
          }
        }
  };
  // one scan per grain: each thread lists a contiguous block of grains into its own buffer (sorted per
  // grain), then the blocks are concatenated in order: the same lists for any thread count
  nl_start_.assign(n + 1, 0);
  const int nth = n > 512 ? max_threads() : 1;
  std::vector<std::vector<int>> part(nth);
  std::vector<int> block(nth + 1);
  for (int t = 0; t <= nth; ++t) block[t] = (int)((int64_t)n * t / nth);
#pragma omp parallel for schedule(static, 1) num_threads(nth)
  for (int t = 0; t < nth; ++t) {
    std::vector<int>& buf = part[t];
    for (int i = block[t]; i < block[t + 1]; ++i) {
      const size_t b = buf.size();
      scan(i, [&](int j) { buf.push_back(j); });
      std::sort(buf.begin() + b, buf.end());
      nl_start_[i + 1] = (int)(buf.size() - b);
    }
  }
  for (int i = 0; i < n; ++i) nl_start_[i + 1] += nl_start_[i];
  const int np = nl_start_[n];
  nl_j_.resize(np);
  hist_.assign(3 * (size_t)np, 0.0);
  for (int t = 0; t < nth; ++t) std::copy(part[t].begin(), part[t].end(), nl_j_.begin() + nl_start_[block[t]]);
#pragma omp parallel for schedule(dynamic, 256) if (n > 512)
  for (int i = 0; i < n; ++i) {
    // tangential history from the previous lists: the pair (i, j) was listed under the smaller of its
    // old indices; seen from the other grain the spring changes sign
    if (!old_start.empty()) {
      const int oi = inv[i];
      for (int b = nl_start_[i]; b < nl_start_[i + 1]; ++b) {
        const int oj = inv[nl_j_[b]];
        const int owner = std::min(oi, oj), other = std::max(oi, oj);
        const double sign = oi < oj ? 1.0 : -1.0;
        for (int a = old_start[owner]; a < old_start[owner + 1]; ++a) {
          if (old_j[a] != other) continue;
          for (int c = 0; c < 3; ++c) hist_[3 * (size_t)b + c] = sign * old_hist[3 * (size_t)a + c];
          break;
        }
      }
    }
  }
  // reverse list: pairs in which grain k is the second member, in increasing pair order
  rev_start_.assign(n + 1, 0);
  for (int p = 0; p < np; ++p) rev_start_[nl_j_[p] + 1]++;
  for (int i = 0; i < n; ++i) rev_start_[i + 1] += rev_start_[i];
  rev_pair_.resize(np);
  {
    std::vector<int> fill(rev_start_.begin(), rev_start_.end() - 1);
    for (int i = 0; i < n; ++i)
      for (int p = nl_start_[i]; p < nl_start_[i + 1]; ++p) rev_pair_[fill[nl_j_[p]]++] = p;
  }
  pf_.assign(3 * (size_t)np, 0.0);
  pc_.assign(3 * (size_t)np, 0.0);
  pn_.assign(4 * (size_t)np, 0.0);
  pe_.assign(np, 0.0);
  pact_.assign(np, 0);
  pm_.resize(np);
  for (int i = 0; i < n; ++i)
    for (int p = nl_start_[i]; p < nl_start_[i + 1]; ++p) {
      const double mi = m_[i], mj = m_[nl_j_[p]];
      pm_[p] = mi * mj / (mi + mj);
    }
  by_id_.resize(n);
  {
    std::vector<int> slot((size_t)n_total_, -1);
    for (int k = 0; k < n; ++k) slot[(size_t)id_[k]] = k;
    int r = 0;
    for (int k : slot)
      if (k >= 0) by_id_[r++] = k;
  }
  eb_.resize(6 * (size_t)n);
#pragma omp parallel for schedule(static) if (n > 512)
  for (int i = 0; i < n; ++i) {
    const Vec3 xi = ld3(x_, i), hl = (0.5 * l_[i]) * ld3(axis_, i);
    const Vec3 e0 = xi - hl, e1 = xi + hl;
    eb_[6 * i] = e0.x; eb_[6 * i + 1] = e0.y; eb_[6 * i + 2] = e0.z;
    eb_[6 * i + 3] = e1.x; eb_[6 * i + 4] = e1.y; eb_[6 * i + 5] = e1.z;
  }
}

void Engine::compute_forces() {
  precompute_geometry();
  const int nth = n_ > 256 ? max_threads() : 1;
  std::vector<double> basal(2 * (size_t)nth, 0.0);
  int flag = 0;
#pragma omp parallel num_threads(nth)
  {
    force_loop();
    reduce_forces(false, false, flag, &basal[2 * (size_t)omp_get_thread_num()]);
  }
  basal_plate_ = basal_plug_ = 0.0;
  for (int t = 0; t < nth; ++t) {
    basal_plate_ += basal[2 * (size_t)t];
    basal_plug_ += basal[2 * (size_t)t + 1];
  }
}

void Engine::force_loop() {
  const int n = n_;
  const double dt = p_.dt, kn = p_.kn, kt = p_.kt;
  const ContactModel model = p_.model;
  const double tolr = p_.parallel_tol;
  const Geometry geo = geo_;
  const GrainHot* const hot = hot_.data();
  // the grain's orifice-rim contacts, written by rim_contacts only (while the orifice is open, the same for
  // every grain of this loop): one per thread (this function runs in each thread), not zeroed per grain
  RimContact rimhit[2];
#pragma omp for schedule(dynamic, 16)
  for (int i = 0; i < n; ++i) {
    const GrainHot& gi = hot[i];
    const Vec3 xi = gi.x, vi = gi.v, wi = gi.w, Pi = gi.P, ui = gi.u;
    const double ri = gi.r, li = gi.l, mi = gi.m;
    // ---- grain-grain
    for (int p = nl_start_[i]; p < nl_start_[i + 1]; ++p) {
      const GrainHot& gj = hot[nl_j_[p]];
      const Vec3 xj = gj.x;
      const double rj = gj.r;
      const double rr = ri + rj;
      Vec3 dc = xi - xj;
      double bound = 0.5 * (li + gj.l) + rr;  // bounding spheres of the two rods
      bool touch = dot(dc, dc) < bound * bound;
      double se = 0, te = 0, d2 = 0;
      if (touch) {
        d2 = seg_seg_dist2_fast(Pi, ui, gj.P, gj.u, gi.uu, gj.uu, se, te);
        touch = d2 < rr * rr;
      }
      if (!touch) {
        pact_[p] = 0;
        hist_[3 * (size_t)p] = hist_[3 * (size_t)p + 1] = hist_[3 * (size_t)p + 2] = 0.0;
        continue;
      }
      const Vec3 Pj = gj.P, uj = gj.u;
      double s, t;
      seg_seg_contact_fast(Pi, ui, Pj, uj, gi.uu, gj.uu, tolr * rr, se, te, d2, s, t);
      // overlap from the exact minimal distance; location and normal from the chosen points
      Vec3 pi = Pi + s * ui, pj = Pj + t * uj, dv = pi - pj;
      double dist = norm(dv);
      double delta = rr - std::sqrt(d2);
      Vec3 nrm = dist > 1e-14 * rr ? (1.0 / dist) * dv : degenerate_normal(ui, uj, xi, xj);
      Vec3 c = 0.5 * (pi + pj) + (0.5 * (rj - ri)) * nrm;
      Vec3 vrel = (vi + cross(wi, c - xi)) - (gj.v + cross(gj.w, c - xj));
      double e;
      Vec3 F = contact_law(model, nrm, delta, vrel, pm_[p], kn, kt, p_.gamman_gg, p_.gammat_gg, p_.mu_gg, dt,
                           &hist_[3 * (size_t)p], e);
      pact_[p] = 1;
      st3(pf_, p, F);
      st3(pc_, p, c);
      pe_[p] = e;
      pn_[4 * (size_t)p] = nrm.x;
      pn_[4 * (size_t)p + 1] = nrm.y;
      pn_[4 * (size_t)p + 2] = nrm.z;
      pn_[4 * (size_t)p + 3] = delta;
    }
    // ---- walls (slots: cylinder end 0/1, base end 0/1, rim side 0/1)
    char act[NW] = {};
    auto wall_contact = [&](int slot, int wid, const Vec3& nrm, double delta, const Vec3& c, double weight = 1.0) {
      Vec3 vrel = vi + cross(wi, c - xi);
      double e;
      size_t k = (size_t)NW * i + slot;
      Vec3 F = weight * contact_law(model, nrm, delta, vrel, mi, kn, kt, p_.gamman_gw, p_.gammat_gw, p_.mu_gw, dt,
                                    &whist_[3 * k], e);
      e *= weight;
      act[slot] = (char)wid;
      wf_[3 * k] = F.x; wf_[3 * k + 1] = F.y; wf_[3 * k + 2] = F.z;
      wc_[3 * k] = c.x; wc_[3 * k + 1] = c.y; wc_[3 * k + 2] = c.z;
      wn_[4 * k] = nrm.x; wn_[4 * k + 1] = nrm.y; wn_[4 * k + 2] = nrm.z; wn_[4 * k + 3] = delta;
      we_[k] = e;
    };
    const Vec3 ends[2] = {Pi, Pi + ui};
    const int nends = li > 0.0 ? 2 : 1;  // a sphere has one vertex
    // an end with rho^2 below (R - r)^2 (less a relative margin far above round-off) cannot touch the cylinder
    const double cyl_in = geo.R_silo - ri, cyl_skip2 = cyl_in > 0.0 ? (1.0 - 1e-9) * cyl_in * cyl_in : -1.0;
    if (geo.has_cylinder) {  // vertex-face: each end sphere against the cylinder
      for (int e = 0; e < nends; ++e) {
        const Vec3 p = ends[e];
        const double rho2 = p.x * p.x + p.y * p.y;
        if (rho2 < cyl_skip2) continue;  // certainly inside (rho < R - r): no contact, no square root
        double rho = std::sqrt(rho2);
        double dist = geo.R_silo - rho, delta = ri - dist;
        if (!(delta > 0.0) || !(rho > 0.0)) continue;
        Vec3 nrm{-p.x / rho, -p.y / rho, 0.0};
        Vec3 q = p - dist * nrm;
        wall_contact(e, WALL_CYLINDER, nrm, delta, 0.5 * (q + p - ri * nrm));
      }
    }
    if (geo.has_base) {
      const double Ro = geo.R_orifice;
      const bool open = !geo.plug_closed && Ro > 0.0;
      // edge-rim contacts (geometry) first, so that a spring can be handed between plate and rim slots
      if (open) rim_contacts(Pi, ui, li, ri, Ro, rimhit);
      // A contact that slides over the orifice edge moves between a plate slot (2 + end) and a rim slot
      // (4, 5) in one step: its tangential spring moves with it (the model's "while in contact").
      const size_t w0 = (size_t)NW * i;
      bool taken[NW] = {};  // a spring is handed on at most once
      auto ended = [&](int k) { return !taken[k] && wact_[w0 + k] == WALL_PLATE && !act[k]; };
      auto carry_spring = [&](int from, int to) {
        for (int c = 0; c < 3; ++c) whist_[3 * (w0 + to) + c] = whist_[3 * (w0 + from) + c];
        taken[from] = true;
      };
      for (int e = 0; e < nends; ++e) {  // vertex-face: each end sphere against the plate (or plug)
        const Vec3 p = ends[e];
        Vec3 nrm{0.0, 0.0, 1.0};
        double delta;
        if (open) {
          if (std::sqrt(p.x * p.x + p.y * p.y) < Ro) continue;  // over the hole: the rim contact takes it
          delta = ri - std::fabs(p.z);
          if (p.z < 0.0) nrm.z = -1.0;  // below the (thin) plate
        } else {
          delta = ri - p.z;  // closed base: solid half-space z < 0
        }
        if (!(delta > 0.0)) continue;
        if (open && !wact_[w0 + 2 + e]) {  // a rim contact that slid out onto the plate at this end
          for (int h = 0; h < 2; ++h)
            if (!rimhit[h].on && ended(4 + h)) { carry_spring(4 + h, 2 + e); break; }
        }
        Vec3 q{p.x, p.y, 0.0};
        Vec3 c = 0.5 * (q + p - ri * nrm);
        int wid = (!open && Ro > 0.0 && std::sqrt(c.x * c.x + c.y * c.y) < Ro) ? WALL_PLUG : WALL_PLATE;
        wall_contact(2 + e, wid, nrm, delta, c);
      }
      for (int h = 0; h < 2; ++h) {
        const RimContact& rh = rimhit[h];
        if (!rh.on) continue;
        if (!wact_[w0 + 4 + h]) {  // new rim contact: from the plate at the nearer end, or the other side
          const int e = (nends == 2 && rh.s >= 0.5) ? 1 : 0;
          if (ended(2 + e)) carry_spring(2 + e, 4 + h);
          else if (!rimhit[1 - h].on && ended(5 - h)) carry_spring(5 - h, 4 + h);
        }
        wall_contact(4 + h, WALL_PLATE, rh.n, rh.delta, rh.c, rh.weight);
      }
    }
    for (int k = 0; k < NW; ++k) {
      size_t kk = (size_t)NW * i + k;
      if (!act[k] && wact_[kk]) {  // ended (a slot inactive since the last step holds zeros already)
        whist_[3 * kk] = whist_[3 * kk + 1] = whist_[3 * kk + 2] = 0.0;
        we_[kk] = 0.0;
      }
      wact_[kk] = act[k];
    }
  }
}

// Sum pair and wall forces per grain in a fixed order (independent of the thread count); with kick,
// also the second half kick of velocity Verlet / leap-frog, with next the first half of the next step.
void Engine::reduce_forces(bool kick, bool next, int& flag, double basal[2]) {
  const int n = n_;
  const double g = p_.g, h = 0.5 * p_.dt;
  // basal load: per-thread partial sums over static blocks (added in thread order by the caller)
  double bp = 0.0, bq = 0.0;
#pragma omp for schedule(static) reduction(| : flag)
  for (int k = 0; k < n; ++k) {
    const Vec3 xk = ld3(x_, k);
    Vec3 F{0.0, 0.0, -m_[k] * g}, T{0.0, 0.0, 0.0};
    for (int s = 0; s < NW; ++s) {
      size_t kk = (size_t)NW * k + s;
      if (!wact_[kk]) continue;
      Vec3 Fw{wf_[3 * kk], wf_[3 * kk + 1], wf_[3 * kk + 2]}, c{wc_[3 * kk], wc_[3 * kk + 1], wc_[3 * kk + 2]};
      F += Fw;
      T += cross(c - xk, Fw);
      if (wact_[kk] == WALL_PLATE) bp += Fw.z;
      else if (wact_[kk] == WALL_PLUG) bq += Fw.z;
    }
    for (int p = nl_start_[k]; p < nl_start_[k + 1]; ++p) {
      if (!pact_[p]) continue;
      Vec3 Fp = ld3(pf_, p);
      F += Fp;
      T += cross(ld3(pc_, p) - xk, Fp);
    }
    for (int r = rev_start_[k]; r < rev_start_[k + 1]; ++r) {
      int p = rev_pair_[r];
      if (!pact_[p]) continue;
      Vec3 Fp = ld3(pf_, p);
      F -= Fp;
      T -= cross(ld3(pc_, p) - xk, Fp);
    }
    st3(f_, k, F);
    st3(t_, k, T);
    if (kick) {
      const double im = inv_m_[k];
      v_[3 * k] += h * im * F.x;
      v_[3 * k + 1] += h * im * F.y;
      v_[3 * k + 2] += h * im * F.z;
      Lm_[3 * k] += h * T.x;
      Lm_[3 * k + 1] += h * T.y;
      Lm_[3 * k + 2] += h * T.z;
    }
    if (next) integrate_grain(k, flag);
  }
  basal[0] = bp;
  basal[1] = bq;
}

// Kick (half), drift, and what the force loop reads of the grain (axis, omega at the half step), plus the
// list-rebuild test (flag |= 1: lists must be rebuilt).
inline void Engine::integrate_grain(int i, int& flag) {
  const double dt = p_.dt, h = 0.5 * p_.dt;
  const double im = inv_m_[i];
  for (int c = 0; c < 3; ++c) {
    v_[3 * i + c] += h * im * f_[3 * i + c];
    Lm_[3 * i + c] += h * t_[3 * i + c];
    x_[3 * i + c] += dt * v_[3 * i + c];
  }
  // rotation: exact free motion of a symmetric top over dt (kick-drift-kick leap-frog):
  // precession about L at |L|/I_perp, spin about the body axis at (L.a)(1/I_par - 1/I_perp)
  Quat q{q_[4 * i], q_[4 * i + 1], q_[4 * i + 2], q_[4 * i + 3]};
  Vec3 L = ld3(Lm_, i);
  double Ln = norm(L);
  if (Ln > 0.0) {
    Vec3 a = qaxis_x(q);
    Quat qs = qaxis_angle((1.0 / Ln) * L, Ln * dt * inv_iperp_[i]);
    double psi = dot(L, a) * (inv_ipar_[i] - inv_iperp_[i]) * dt;
    Quat qb = qaxis_angle(Vec3{1.0, 0.0, 0.0}, psi);
    q = qnormalized(qmul(qmul(qs, q), qb));
    q_[4 * i] = q.w;
    q_[4 * i + 1] = q.x;
    q_[4 * i + 2] = q.y;
    q_[4 * i + 3] = q.z;
  }
  Vec3 a = qaxis_x(q);
  Vec3 om = inv_iperp_[i] * L + (dot(L, a) * (inv_ipar_[i] - inv_iperp_[i])) * a;
  st3(axis_, i, a);
  set_hot(i, a, om);
  // every point of the segment moved less than the larger of its two end displacements
  const Vec3 xi = ld3(x_, i), hl = (0.5 * l_[i]) * a;
  const Vec3 e0 = xi - hl - Vec3{eb_[6 * i], eb_[6 * i + 1], eb_[6 * i + 2]};
  const Vec3 e1 = xi + hl - Vec3{eb_[6 * i + 3], eb_[6 * i + 4], eb_[6 * i + 5]};
  if (std::max(dot(e0, e0), dot(e1, e1)) > 0.25 * p_.skin * p_.skin) flag |= 1;
  if (geo_.has_removal && xi.z < geo_.z_remove) flag |= 1;
}

void Engine::integrate_first_half(int& flag) {
#pragma omp for schedule(static) reduction(| : flag)
  for (int i = 0; i < n_; ++i) integrate_grain(i, flag);
}

// One parallel region per call: per step the threads meet at three barriers (after the first half, the
// list rebuild and the force loop); the second half kick and the next step's first half share one sweep.
void Engine::step(int64_t nsteps) {
  if (nsteps <= 0) return;
  const int nth = n_ > 256 ? max_threads() : 1;
  std::vector<double> basal(2 * (size_t)nth, 0.0);
  int flag = 0;
#pragma omp parallel num_threads(nth)
  {
    double* const my_basal = &basal[2 * (size_t)omp_get_thread_num()];
    integrate_first_half(flag);
    for (int64_t s = 0; s < nsteps; ++s) {
#pragma omp single
      {
        if (flag) build_lists(true);  // (recomputes axis/omega for the compacted set)
        flag = 0;
      }
      force_loop();
      reduce_forces(true, s + 1 < nsteps, flag, my_basal);
    }
  }
  basal_plate_ = basal_plug_ = 0.0;
  for (int t = 0; t < nth; ++t) {
    basal_plate_ += basal[2 * (size_t)t];
    basal_plug_ += basal[2 * (size_t)t + 1];
  }
  for (int64_t s = 0; s < nsteps; ++s) {
    ++nstep_;
    time_ += p_.dt;
  }
}

void Engine::energies(double out[4]) const {
  double kt = 0, kr = 0, pg = 0, el = 0;
  for (int i = 0; i < n_; ++i) {
    Vec3 vi = ld3(v_, i), Li = ld3(Lm_, i);
    Quat qi{q_[4 * i], q_[4 * i + 1], q_[4 * i + 2], q_[4 * i + 3]};
    Vec3 a = qaxis_x(qi);
    double La = dot(Li, a);
    kt += 0.5 * m_[i] * dot(vi, vi);
    kr += 0.5 * ((dot(Li, Li) - La * La) / iperp_[i] + La * La / ipar_[i]);
    pg += m_[i] * p_.g * x_[3 * i + 2];
    for (int s = 0; s < NW; ++s) el += we_[(size_t)NW * i + s];
  }
  for (size_t p = 0; p < pact_.size(); ++p)
    if (pact_[p]) el += pe_[p];
  out[0] = kt;
  out[1] = kr;
  out[2] = pg;
  out[3] = el;
}

int64_t Engine::n_contacts_last() const {
  int64_t c = 0;
  for (char a : pact_) c += a ? 1 : 0;
  for (char a : wact_) c += a ? 1 : 0;
  return c;
}

std::vector<ContactRecord> Engine::contacts() const {
  std::vector<ContactRecord> out;
  for (int i = 0; i < n_; ++i) {
    for (int p = nl_start_[i]; p < nl_start_[i + 1]; ++p) {
      if (!pact_[p]) continue;
      ContactRecord c;
      c.i = id_[i];
      c.j = id_[nl_j_[p]];
      c.wall = WALL_NONE;
      c.force = ld3(pf_, p);
      c.point = ld3(pc_, p);
      c.normal = {pn_[4 * (size_t)p], pn_[4 * (size_t)p + 1], pn_[4 * (size_t)p + 2]};
      c.overlap = pn_[4 * (size_t)p + 3];
      out.push_back(c);
    }
    for (int s = 0; s < NW; ++s) {
      size_t k = (size_t)NW * i + s;
      if (!wact_[k]) continue;
      ContactRecord c;
      c.i = id_[i];
      c.j = -1;
      c.wall = wact_[k];
      c.force = {wf_[3 * k], wf_[3 * k + 1], wf_[3 * k + 2]};
      c.point = {wc_[3 * k], wc_[3 * k + 1], wc_[3 * k + 2]};
      c.normal = {wn_[4 * k], wn_[4 * k + 1], wn_[4 * k + 2]};
      c.overlap = wn_[4 * k + 3];
      out.push_back(c);
    }
  }
  return out;
}

}  // namespace refstep
