// Reference DEM engine for true spherocylinders (linear spring-dashpot + tangential history,
// LIGGGHTS hooke/stiffness + tangential history conventions).  C++17, OpenMP, no Python.
#pragma once
#include <algorithm>
#include <cstdint>
#include <vector>

#include "geometry.hpp"
#include "vec3.hpp"

namespace refstep {

// Revision of the contact model (recorded with every run).  The revisions share every rule but the
// Coulomb cap of the tangential force Ft = -kt dt - meff gt vt (dt: tangential spring, m; vt: tangential
// relative velocity at the contact point, m/s):
//   SpringCap (2): LIGGGHTS `tangential history` - the cap bounds the spring force, |kt dt| <= mu|Fn|;
//                  on a slip the spring is rescaled onto the cap and no damping is added, while sticking
//                  Ft = -kt dt - meff gt vt (which may exceed mu|Fn|);
//   TotalCap  (3): the paper (section 3) - the cap bounds the whole force, |Ft| = min(|-kt dt - meff gt vt|,
//                  mu|Fn|) along the trial force; on a slip the spring is set to dt = -(Ft + meff gt vt)/kt,
//                  so that the trial force of an unchanged vt is the capped force (LAMMPS gran/hooke/history).
enum class ContactModel : int { SpringCap = 2, TotalCap = 3 };

struct ContactParams {
  ContactModel model = ContactModel::TotalCap;
  double kn = 0, kt = 0;               // N/m (kt > 0)
  double gamman_gg = 0, gamman_gw = 0;  // 1/s (damping force = m_eff * gamman * v_n)
  double gammat_gg = 0, gammat_gw = 0;  // 1/s
  double mu_gg = 0, mu_gw = 0;
  double g = 9.8;                       // gravity along -z, m/s^2
  double dt = 1e-6;                     // s
  double skin = 0;                      // neighbour-list skin (m)
  double parallel_tol = 1e-9;           // flat-region tolerance, relative to r_i + r_j (see geometry.hpp)
};

struct Geometry {
  bool has_cylinder = true;
  double R_silo = 0;       // inner radius of the cylinder (axis z)
  bool has_base = true;    // plate at z = 0
  double R_orifice = 0;    // orifice radius (0: no hole)
  bool plug_closed = true; // plug in place: the base is the full plane z = 0
  bool has_removal = true;
  double z_remove = -1;    // grains whose centre falls below are removed (discharged)
};

enum WallId : int { WALL_NONE = 0, WALL_CYLINDER = 1, WALL_PLATE = 2, WALL_PLUG = 3 };

struct ContactRecord {
  int64_t i, j;     // grain ids (j = -1: wall)
  int wall;         // WallId
  Vec3 force;       // on i
  Vec3 point;       // contact point (middle of the overlap along the normal)
  Vec3 normal;      // unit, from j (or the wall) towards i
  double overlap;
};

class Engine {
 public:
  // x, axis, v, omega: n*3 (space frame); d, L: n (diameter, tip-to-tip length); density kg/m^3.
  // quat (optional, n*4 w,x,y,z): orientation; if empty it is built from axis (rod along body x).
  Engine(const ContactParams& p, const Geometry& geo, int n, const double* x, const double* axis,
         const double* quat, const double* v, const double* omega, const double* d, const double* L,
         double density);

  void step(int64_t nsteps);
  // Forces/torques at the current state (history of the current step is updated, as in a step).
  void compute_forces();
  std::vector<ContactRecord> contacts() const;  // of the last force evaluation

  // state
  int n() const { return n_; }
  double time() const { return time_; }
  int64_t steps_done() const { return nstep_; }
  int64_t n_removed() const { return n_removed_; }
  double removed_mass() const { return removed_mass_; }
  int64_t n_rebuilds() const { return n_rebuilds_; }
  void set_plug(bool closed) { geo_.plug_closed = closed; }
  bool plug_closed() const { return geo_.plug_closed; }
  const ContactParams& params() const { return p_; }
  void set_dt(double dt) { p_.dt = dt; }

  // energies (J): kinetic translational, rotational, gravitational (m g z), elastic (springs)
  void energies(double out[4]) const;
  // vertical load of the grains on the base (N, positive downward): plate (with rim), plug
  double basal_force_plate() const { return basal_plate_; }
  double basal_force_plug() const { return basal_plug_; }

  // array access (current n): copies in ascending grain id (the internal order is spatial, see build_lists)
  std::vector<double> x() const { return by_id(x_, 3); }
  std::vector<double> v() const { return by_id(v_, 3); }
  std::vector<double> q() const { return by_id(q_, 4); }
  std::vector<double> force() const { return by_id(f_, 3); }
  std::vector<double> torque() const { return by_id(t_, 3); }
  std::vector<int64_t> ids() const { return by_id(id_, 1); }
  std::vector<double> mass() const { return by_id(m_, 1); }
  std::vector<double> axes() const;
  std::vector<double> omega() const;
  std::vector<double> angmom() const { return by_id(Lm_, 3); }
  void inertia(int i, double& ipar, double& iperp) const { ipar = ipar_[i]; iperp = iperp_[i]; }
  double max_length() const { return Lmax_; }
  int64_t n_pairs_listed() const { return (int64_t)nl_j_.size(); }
  int64_t n_contacts_last() const;

  // in-place state setters (same n, ascending grain id)
  void set_velocities(const double* v);
  void set_omega(const double* w);

 private:
  template <class T>
  std::vector<T> by_id(const std::vector<T>& a, int w) const {
    std::vector<T> out((size_t)w * n_);
    for (int r = 0; r < n_; ++r) std::copy_n(a.begin() + (size_t)w * by_id_[r], w, out.begin() + (size_t)w * r);
    return out;
  }
  void build_lists(bool allow_removal);
  void precompute_geometry();
  // The parts of a step.  Each is an orphaned OpenMP work-sharing loop: called inside a parallel region
  // (step: one region per call) its grains are shared among the threads, outside one it runs serially.
  void integrate_grain(int i, int& flag);        // first half kick, drift, hot_[i], list-rebuild test
  void integrate_first_half(int& flag);
  void force_loop();
  // Sum of pair and wall forces per grain (fixed order); kick: second half kick; next: then the first half
  // of the next step for the same grain (integrate_grain), so that a step sweeps the grains twice, not three
  // times.  basal: this thread's partial sums (plate, plug).
  void reduce_forces(bool kick, bool next, int& flag, double basal[2]);
  void set_hot(int i, const Vec3& a, const Vec3& om);

  ContactParams p_;
  Geometry geo_;
  int n_ = 0;
  int n_total_ = 0;  // grains at construction (ids are 0 .. n_total_ - 1)
  double time_ = 0;
  int64_t nstep_ = 0, n_removed_ = 0, n_rebuilds_ = 0;
  double removed_mass_ = 0, Lmax_ = 0;
  double basal_plate_ = 0, basal_plug_ = 0;

  // per grain
  std::vector<double> x_, v_, q_, Lm_, f_, t_;
  std::vector<double> r_, l_, m_, ipar_, iperp_;
  std::vector<double> inv_m_, inv_ipar_, inv_iperp_;  // 1/m, 1/I_par, 1/I_perp (no divisions per step)
  std::vector<int64_t> id_;
  std::vector<int> by_id_;  // internal indices in ascending id
  std::vector<double> eb_;  // segment end points at the last list build (6 per grain)
  // derived per step
  std::vector<double> axis_;  // axis (space)
  // what the force loop reads of a grain, packed in one record (refreshed before every force loop)
  struct GrainHot {
    Vec3 x, P, u, v, w;  // centre, segment start x - (l/2) a, segment l a (m); velocity (m/s), omega (1/s)
    double r, l, m, uu;  // sphero-radius, segment length (m), mass (kg), |u|^2 (m^2)
  };
  std::vector<GrainHot> hot_;

  // neighbour half list (CSR, j > i sorted), pair slots
  std::vector<int> nl_start_, nl_j_;
  std::vector<double> hist_;      // 3 per pair: tangential spring
  std::vector<double> pf_, pc_;   // 3 per pair: force on i, contact point
  std::vector<double> pe_;        // elastic energy per pair
  std::vector<double> pn_;        // 4 per pair: normal, overlap (for records)
  std::vector<double> pm_;        // effective mass m_i m_j / (m_i + m_j) per pair (kg)
  std::vector<char> pact_;
  std::vector<int> rev_start_, rev_pair_;

  // walls: 6 slots per grain: cylinder end 0, end 1; base (plate or plug) end 0, end 1; rim edge on
  // either side of the segment's point nearest the axis (a rod bridging the hole touches it twice)
  static constexpr int NW = 6;
  std::vector<double> whist_, wf_, wc_, wn_, we_;  // 3,3,3,4,1 per slot
  std::vector<char> wact_;                          // wall id per slot (0: inactive)
};

// The instruction set the core was compiled for: one scalar float64 path, no run-time dispatch and no FMA
// contraction, so that every build steps the same trajectories bit for bit.
const char* kernel_path();

// Exact principal moments of a spherocylinder (cylinder + two hemispherical caps).
void spherocylinder_inertia(double d, double L, double density, double& mass, double& ipar, double& iperp);

}  // namespace refstep
