// Thin nanobind layer over the reference engine (all arrays are copied in and out, float64).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <stdexcept>
#include <string>
#ifdef _OPENMP
#include <omp.h>
#endif
#include <vector>

#include "engine.hpp"
#include "geometry.hpp"

namespace nb = nanobind;
using namespace refstep;

using InArr = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using OutArr = nb::ndarray<nb::numpy, double>;

template <class T>
static nb::ndarray<nb::numpy, T> to_numpy(std::vector<T> v, std::vector<size_t> shape) {
  auto* p = new std::vector<T>(std::move(v));
  nb::capsule owner(p, [](void* q) noexcept { delete static_cast<std::vector<T>*>(q); });
  return nb::ndarray<nb::numpy, T>(p->data(), shape.size(), shape.data(), owner);
}

static const double* ptr_or_null(const InArr& a, size_t expect, const char* what) {
  if (a.size() == 0) return nullptr;
  if (a.size() != expect) throw std::invalid_argument(std::string("wrong size for ") + what);
  return a.data();
}

static Vec3 v3(const InArr& a) {
  if (a.size() != 3) throw std::invalid_argument("expected a 3-vector");
  return {a.data()[0], a.data()[1], a.data()[2]};
}

NB_MODULE(_refstep, m) {
  m.doc() = "Reference spherocylinder DEM step (C++ core; see silowf.reference)";

  nb::enum_<ContactModel>(m, "ContactModel", nb::is_arithmetic(),
                          "Contact-model revision: the Coulomb cap of the tangential force (see engine.hpp)")
      .value("SPRING_CAP", ContactModel::SpringCap, "2: LIGGGHTS tangential history (the spring is capped)")
      .value("TOTAL_CAP", ContactModel::TotalCap, "3: the paper (spring + damping capped)")
      // str() and format() give the revision number, as for the standard library's IntEnum
      .def("__str__", [](ContactModel m) { return std::to_string(static_cast<int>(m)); });

  nb::class_<ContactParams>(m, "ContactParams")
      .def(nb::init<>())
      .def_rw("model", &ContactParams::model)
      .def_rw("kn", &ContactParams::kn)
      .def_rw("kt", &ContactParams::kt)
      .def_rw("gamman_gg", &ContactParams::gamman_gg)
      .def_rw("gamman_gw", &ContactParams::gamman_gw)
      .def_rw("gammat_gg", &ContactParams::gammat_gg)
      .def_rw("gammat_gw", &ContactParams::gammat_gw)
      .def_rw("mu_gg", &ContactParams::mu_gg)
      .def_rw("mu_gw", &ContactParams::mu_gw)
      .def_rw("g", &ContactParams::g)
      .def_rw("dt", &ContactParams::dt)
      .def_rw("skin", &ContactParams::skin)
      .def_rw("parallel_tol", &ContactParams::parallel_tol);

  nb::class_<Geometry>(m, "Geometry")
      .def(nb::init<>())
      .def_rw("has_cylinder", &Geometry::has_cylinder)
      .def_rw("R_silo", &Geometry::R_silo)
      .def_rw("has_base", &Geometry::has_base)
      .def_rw("R_orifice", &Geometry::R_orifice)
      .def_rw("plug_closed", &Geometry::plug_closed)
      .def_rw("has_removal", &Geometry::has_removal)
      .def_rw("z_remove", &Geometry::z_remove);

  nb::class_<Engine>(m, "Engine")
      .def(
          "__init__",
          [](Engine* self, const ContactParams& p, const Geometry& g, InArr x, InArr axis, InArr quat, InArr v,
             InArr w, InArr d, InArr L, double density) {
            size_t n = x.size() / 3;
            if (x.size() != 3 * n) throw std::invalid_argument("positions must be (n, 3)");
            if (d.size() != n || L.size() != n) throw std::invalid_argument("d and L must have n entries");
            const double* qa = ptr_or_null(quat, 4 * n, "quaternions");
            const double* ax = ptr_or_null(axis, 3 * n, "axes");
            if (!qa && !ax && n > 0) throw std::invalid_argument("need axes or quaternions");
            {
              nb::gil_scoped_release rel;
              new (self) Engine(p, g, (int)n, x.data(), ax, qa, ptr_or_null(v, 3 * n, "velocities"),
                                ptr_or_null(w, 3 * n, "angular velocities"), d.data(), L.data(), density);
            }
          },
          nb::arg("params"), nb::arg("geometry"), nb::arg("x"), nb::arg("axis"), nb::arg("quat"), nb::arg("v"),
          nb::arg("omega"), nb::arg("d"), nb::arg("L"), nb::arg("density"))
      .def("step", &Engine::step, nb::arg("n"), nb::call_guard<nb::gil_scoped_release>())
      .def("compute_forces", &Engine::compute_forces, nb::call_guard<nb::gil_scoped_release>())
      .def_prop_ro("n", &Engine::n)
      .def_prop_ro("time", &Engine::time)
      .def_prop_ro("steps_done", &Engine::steps_done)
      .def_prop_ro("n_removed", &Engine::n_removed)
      .def_prop_ro("removed_mass", &Engine::removed_mass)
      .def_prop_ro("n_rebuilds", &Engine::n_rebuilds)
      .def_prop_ro("n_pairs_listed", &Engine::n_pairs_listed)
      .def_prop_ro("n_contacts", &Engine::n_contacts_last)
      .def_prop_ro("max_length", &Engine::max_length)
      .def_prop_ro("plug_closed", &Engine::plug_closed)
      .def("set_plug", &Engine::set_plug, nb::arg("closed"))
      .def("set_dt", &Engine::set_dt)
      .def_prop_ro("dt", [](const Engine& e) { return e.params().dt; })
      .def("energies",
           [](const Engine& e) {
             double o[4];
             e.energies(o);
             return std::make_tuple(o[0], o[1], o[2], o[3]);
           })
      .def_prop_ro("basal_force_plate", &Engine::basal_force_plate)
      .def_prop_ro("basal_force_plug", &Engine::basal_force_plug)
      .def("positions", [](const Engine& e) { return to_numpy(e.x(), {(size_t)e.n(), 3}); })
      .def("velocities", [](const Engine& e) { return to_numpy(e.v(), {(size_t)e.n(), 3}); })
      .def("quaternions", [](const Engine& e) { return to_numpy(e.q(), {(size_t)e.n(), 4}); })
      .def("axes", [](const Engine& e) { return to_numpy(e.axes(), {(size_t)e.n(), 3}); })
      .def("angular_velocities", [](const Engine& e) { return to_numpy(e.omega(), {(size_t)e.n(), 3}); })
      .def("angular_momenta", [](const Engine& e) { return to_numpy(e.angmom(), {(size_t)e.n(), 3}); })
      .def("forces", [](const Engine& e) { return to_numpy(e.force(), {(size_t)e.n(), 3}); })
      .def("torques", [](const Engine& e) { return to_numpy(e.torque(), {(size_t)e.n(), 3}); })
      .def("ids", [](const Engine& e) { return to_numpy(e.ids(), {(size_t)e.n()}); })
      .def("masses", [](const Engine& e) { return to_numpy(e.mass(), {(size_t)e.n()}); })
      .def("set_velocities",
           [](Engine& e, InArr v) {
             if (v.size() != 3 * (size_t)e.n()) throw std::invalid_argument("velocities must be (n, 3)");
             e.set_velocities(v.data());
           })
      .def("set_angular_velocities",
           [](Engine& e, InArr w) {
             if (w.size() != 3 * (size_t)e.n()) throw std::invalid_argument("angular velocities must be (n, 3)");
             e.set_omega(w.data());
           })
      .def("contacts", [](const Engine& e) {
        auto c = e.contacts();
        size_t k = c.size();
        std::vector<int64_t> i(k), j(k), wall(k);
        std::vector<double> f(3 * k), p(3 * k), nrm(3 * k), ov(k);
        for (size_t a = 0; a < k; ++a) {
          i[a] = c[a].i;
          j[a] = c[a].j;
          wall[a] = c[a].wall;
          f[3 * a] = c[a].force.x; f[3 * a + 1] = c[a].force.y; f[3 * a + 2] = c[a].force.z;
          p[3 * a] = c[a].point.x; p[3 * a + 1] = c[a].point.y; p[3 * a + 2] = c[a].point.z;
          nrm[3 * a] = c[a].normal.x; nrm[3 * a + 1] = c[a].normal.y; nrm[3 * a + 2] = c[a].normal.z;
          ov[a] = c[a].overlap;
        }
        nb::dict dct;
        dct["i"] = to_numpy(std::move(i), {k});
        dct["j"] = to_numpy(std::move(j), {k});
        dct["wall"] = to_numpy(std::move(wall), {k});
        dct["force"] = to_numpy(std::move(f), {k, 3});
        dct["contact_point"] = to_numpy(std::move(p), {k, 3});
        dct["normal"] = to_numpy(std::move(nrm), {k, 3});
        dct["overlap"] = to_numpy(std::move(ov), {k});
        return dct;
      });

  // ---- geometry kernels (for tests and validation)
  m.def("seg_seg_dist2_fast", [](InArr P0, InArr u, InArr Q0, InArr v) {
    return seg_seg_dist2_fast(v3(P0), v3(u), v3(Q0), v3(v));
  });
  m.def("seg_seg_contact", [](InArr P0, InArr u, InArr Q0, InArr v, double tol) {
    double s, t;
    seg_seg_contact(v3(P0), v3(u), v3(Q0), v3(v), tol, s, t);
    return std::make_tuple(s, t);
  });
  m.def("seg_seg_contact_fast", [](InArr P0, InArr u, InArr Q0, InArr v, double tol) {
    double se, te, s, t;
    Vec3 a = v3(P0), b = v3(u), c = v3(Q0), d = v3(v);
    double d2 = seg_seg_dist2_fast(a, b, c, d, se, te);
    seg_seg_contact_fast(a, b, c, d, tol, se, te, d2, s, t);
    return std::make_tuple(s, t);
  });
  m.def(
      "seg_circle_distance",
      [](InArr P0, InArr u, double Ro, double s_lo, double s_hi) {
        double s;
        double dd = seg_circle_distance(v3(P0), v3(u), Ro, s, s_lo, s_hi);
        return std::make_tuple(dd, s);
      },
      nb::arg("P0"), nb::arg("u"), nb::arg("Ro"), nb::arg("s_lo") = 0.0, nb::arg("s_hi") = 1.0);
  m.def("annulus_distance", [](InArr p, double Ro) { return std::sqrt(annulus_dist2(v3(p), Ro)); });
  m.def("spherocylinder_inertia", [](double d, double L, double density) {
    double mass, ipar, iperp;
    spherocylinder_inertia(d, L, density, mass, ipar, iperp);
    return std::make_tuple(mass, ipar, iperp);
  });
  m.def("set_threads", [](int k) {
#ifdef _OPENMP
    if (k > 0) omp_set_num_threads(k);
#else
    (void)k;
#endif
  });
  m.def("kernel_path", &kernel_path);  // the instruction set the core was compiled for
  m.def("max_threads", []() -> int {
#ifdef _OPENMP
    return omp_get_max_threads();
#else
    return 1;
#endif
  });
}
