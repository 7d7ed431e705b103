// Thin nanobind layer over the cg core (all checks on shapes happen here; the core trusts its input).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/array.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <array>
#include <optional>
#include <stdexcept>
#include <string>

#include "deposit.hpp"
#include "kernel.hpp"
#include "numerics.hpp"

namespace nb = nanobind;
using namespace nb::literals;

using CArr = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using MArr = nb::ndarray<double, nb::c_contig, nb::device::cpu>;

namespace {

void require(bool ok, const std::string& msg) {
  if (!ok) throw std::invalid_argument(msg);
}

size_t rows(const CArr& a) { return a.ndim() == 0 ? 0 : a.shape(0); }
size_t row_len(const CArr& a) {
  size_t s = 1;
  for (size_t d = 1; d < a.ndim(); ++d) s *= a.shape(d);
  return s;
}

cg::CartGrid make_cart(std::array<double, 3> lo, std::array<double, 3> h, std::array<long, 3> n,
                       std::array<bool, 3> periodic) {
  cg::CartGrid g;
  for (int d = 0; d < 3; ++d) {
    require(n[d] > 0 && h[d] > 0, "grid shape and spacing must be positive");
    g.lo[d] = lo[d];
    g.h[d] = h[d];
    g.n[d] = n[d];
    g.periodic[d] = periodic[d];
  }
  return g;
}

cg::RZGrid make_rz(double dr, double zlo, double dz, long nr, long nz) {
  require(nr > 0 && nz > 0 && dr > 0 && dz > 0, "grid shape and spacing must be positive");
  return cg::RZGrid{dr, zlo, dz, nr, nz};
}

}  // namespace

NB_MODULE(_core, m) {
  m.doc() = "cg native core: coarse-graining kernels and grid deposition (float64, OpenMP)";

  m.def("max_threads", &cg::max_threads);

  // Instruction-set path of the hot kernels (see numerics.hpp): the best the CPU supports, unless forced with
  // the environment variable SILOWF_CG_ISA=avx512|avx2|baseline|auto (read at import) or set_isa.
  m.def(
      "isa", [] { return std::string(cg::isa_name(cg::active_isa())); },
      "The kernel path taken now: 'avx512', 'avx2' or 'baseline'.");
  m.def(
      "best_isa", [] { return std::string(cg::isa_name(cg::best_isa())); },
      "The best kernel path this CPU (and build) supports.");
  m.def(
      "supported_isas",
      [] {
        std::vector<std::string> out;
        for (cg::Isa i : {cg::Isa::Avx512, cg::Isa::Avx2, cg::Isa::Baseline})
          if (i <= cg::best_isa()) out.emplace_back(cg::isa_name(i));
        return out;
      },
      "The kernel paths this CPU can take, best first.");
  m.def(
      "set_isa",
      [](const std::string& name) {
        cg::Isa want;
        bool is_auto;
        require(cg::parse_isa(name.c_str(), want, is_auto),
                "unknown kernel path '" + name + "' (avx512, avx2, baseline or auto)");
        if (!is_auto && want > cg::best_isa())
          throw std::invalid_argument("kernel path '" + name + "' is not supported by this CPU (best: " +
                                      cg::isa_name(cg::best_isa()) + ")");
        return std::string(cg::isa_name(cg::set_isa(want)));
      },
      "name"_a, "Force the kernel path ('avx512', 'avx2', 'baseline'; 'auto': the best); returns the path taken.");
  {
    const std::string env = cg::isa_env_value();
    cg::Isa want;
    bool is_auto;
    if (!cg::isa_env_ok()) {
      const std::string msg = "SILOWF_CG_ISA='" + env + "' is not one of avx512, avx2, baseline, auto: using " +
                              cg::isa_name(cg::active_isa());
      if (PyErr_WarnEx(PyExc_RuntimeWarning, msg.c_str(), 1) < 0) throw nb::python_error();
    } else if (cg::parse_isa(env.c_str(), want, is_auto) && !is_auto && want > cg::best_isa()) {
      const std::string msg = "SILOWF_CG_ISA='" + env + "' is not supported by this CPU: using " +
                              cg::isa_name(cg::active_isa());
      if (PyErr_WarnEx(PyExc_RuntimeWarning, msg.c_str(), 1) < 0) throw nb::python_error();
    }
  }

  m.def(
      "kernel_info",
      [](int type, double w, double rc) {
        cg::Kernel k = cg::Kernel::make(type, w, rc);
        return std::make_pair(k.norm, k.shift);
      },
      "type"_a, "width"_a, "cutoff"_a, "(1/A, shift) of the normalised truncated kernel");

  m.def(
      "kernel_values",
      [](int type, double w, double rc, CArr d2, MArr out) {
        cg::Kernel k = cg::Kernel::make(type, w, rc);
        require(d2.size() == out.size(), "size mismatch");
        for (size_t i = 0; i < d2.size(); ++i) out.data()[i] = k.value(d2.data()[i]);
      },
      "type"_a, "width"_a, "cutoff"_a, "d2"_a, "out"_a);

  m.def(
      "psi_points",
      [](int type, double w, double rc, std::array<double, 3> a, std::array<double, 3> b, CArr x,
         MArr out) {
        cg::Kernel k = cg::Kernel::make(type, w, rc);
        require(x.ndim() == 2 && x.shape(1) == 3, "x must be (n, 3)");
        require(out.size() == x.shape(0), "out must have n entries");
        cg::psi_points(k, a.data(), b.data(), x.shape(0), x.data(), out.data());
      },
      "type"_a, "width"_a, "cutoff"_a, "a"_a, "b"_a, "x"_a, "out"_a);

  m.def(
      "gauss_legendre",
      [](int n) {
        std::vector<double> x, w;
        cg::gauss_legendre(n, x, w);
        return std::make_pair(x, w);
      },
      "n"_a);

  m.def(
      "deposit_points_cart",
      [](std::array<double, 3> lo, std::array<double, 3> h, std::array<long, 3> n,
         std::array<bool, 3> periodic, int type, double w, double rc, CArr pos, CArr q, MArr out,
         std::optional<MArr> grad, int nthreads) {
        cg::CartGrid g = make_cart(lo, h, n, periodic);
        cg::Kernel k = cg::Kernel::make(type, w, rc);
        const size_t np = rows(pos);
        require(pos.ndim() == 2 && pos.shape(1) == 3, "positions must be (n, 3)");
        require(rows(q) == np, "quantities must have one row per particle");
        const size_t nq = row_len(q);
        require(out.size() == g.nodes() * nq, "out has the wrong size");
        double* gp = nullptr;
        if (grad) {
          require(grad->size() == g.nodes() * nq * 3, "grad has the wrong size");
          gp = grad->data();
        }
        nb::gil_scoped_release rel;
        cg::deposit_points_cart(g, k, np, pos.data(), nq, q.data(), out.data(), gp, nthreads);
      },
      "lo"_a, "h"_a, "n"_a, "periodic"_a, "type"_a, "width"_a, "cutoff"_a, "pos"_a, "q"_a, "out"_a,
      "grad"_a.none(), "nthreads"_a = 0);

  m.def(
      "deposit_kinetic_cart",
      [](std::array<double, 3> lo, std::array<double, 3> h, std::array<long, 3> n,
         std::array<bool, 3> periodic, int type, double w, double rc, CArr pos, CArr vel, CArr mass,
         CArr V, MArr out, int nthreads) {
        cg::CartGrid g = make_cart(lo, h, n, periodic);
        cg::Kernel k = cg::Kernel::make(type, w, rc);
        const size_t np = rows(pos);
        require(pos.ndim() == 2 && pos.shape(1) == 3, "positions must be (n, 3)");
        require(vel.size() == 3 * np && mass.size() == np, "velocities/masses do not match positions");
        require(V.size() == g.nodes() * 3 && out.size() == g.nodes() * 6, "field sizes do not match grid");
        nb::gil_scoped_release rel;
        cg::deposit_kinetic_cart(g, k, np, pos.data(), vel.data(), mass.data(), V.data(), out.data(),
                                 nthreads);
      },
      "lo"_a, "h"_a, "n"_a, "periodic"_a, "type"_a, "width"_a, "cutoff"_a, "pos"_a, "vel"_a, "mass"_a,
      "V"_a, "out"_a, "nthreads"_a = 0);

  m.def(
      "deposit_segments_cart",
      [](std::array<double, 3> lo, std::array<double, 3> h, std::array<long, 3> n,
         std::array<bool, 3> periodic, int type, double w, double rc, CArr a, CArr b, CArr q, MArr out,
         int nthreads) {
        cg::CartGrid g = make_cart(lo, h, n, periodic);
        cg::Kernel k = cg::Kernel::make(type, w, rc);
        const size_t ns = rows(a);
        require(a.ndim() == 2 && a.shape(1) == 3 && b.size() == 3 * ns, "segment ends must be (n, 3)");
        require(rows(q) == ns, "one quantity row per segment");
        const size_t nq = row_len(q);
        require(out.size() == g.nodes() * nq, "out has the wrong size");
        nb::gil_scoped_release rel;
        cg::deposit_segments_cart(g, k, ns, a.data(), b.data(), nq, q.data(), out.data(), nthreads);
      },
      "lo"_a, "h"_a, "n"_a, "periodic"_a, "type"_a, "width"_a, "cutoff"_a, "a"_a, "b"_a, "q"_a, "out"_a,
      "nthreads"_a = 0);

  m.def(
      "deposit_points_rz",
      [](double dr, double zlo, double dz, long nr, long nz, int type, double w, double rc, CArr pos,
         CArr sc, CArr vec, CArr ten, MArr out_s, MArr out_v, MArr out_t, int ntheta, int nthreads) {
        cg::RZGrid g = make_rz(dr, zlo, dz, nr, nz);
        cg::Kernel k = cg::Kernel::make(type, w, rc);
        const size_t np = rows(pos);
        require(pos.ndim() == 2 && pos.shape(1) == 3, "positions must be (n, 3)");
        const size_t ns = np ? sc.size() / np : 0, nv = np ? vec.size() / (3 * np) : 0,
                     nt = np ? ten.size() / (9 * np) : 0;
        require(sc.size() == ns * np && vec.size() == nv * 3 * np && ten.size() == nt * 9 * np,
                "per-particle arrays do not match positions");
        require(out_s.size() == g.nodes() * ns && out_v.size() == g.nodes() * nv * 3 &&
                    out_t.size() == g.nodes() * nt * 9,
                "output sizes do not match the grid");
        require(ntheta >= 1 && ntheta <= 256, "ntheta must be in 1..256");
        nb::gil_scoped_release rel;
        cg::deposit_points_rz(g, k, np, pos.data(), ns, ns ? sc.data() : nullptr, nv,
                              nv ? vec.data() : nullptr, nt, nt ? ten.data() : nullptr, out_s.data(),
                              out_v.data(), out_t.data(), ntheta, nthreads);
      },
      "dr"_a, "zlo"_a, "dz"_a, "nr"_a, "nz"_a, "type"_a, "width"_a, "cutoff"_a, "pos"_a, "sc"_a,
      "vec"_a, "ten"_a, "out_s"_a, "out_v"_a, "out_t"_a, "ntheta"_a = 16, "nthreads"_a = 0);

  m.def(
      "deposit_segments_rz",
      [](double dr, double zlo, double dz, long nr, long nz, int type, double w, double rc, CArr a, CArr b,
         CArr ten, MArr out_t, int ntheta, double points_per_width, int nthreads) {
        cg::RZGrid g = make_rz(dr, zlo, dz, nr, nz);
        cg::Kernel k = cg::Kernel::make(type, w, rc);
        const size_t ns = rows(a);
        require(a.ndim() == 2 && a.shape(1) == 3 && b.size() == 3 * ns, "segment ends must be (n, 3)");
        const size_t nt = ns ? ten.size() / (9 * ns) : 0;
        require(ten.size() == nt * 9 * ns, "tensors must be (n, nt, 3, 3)");
        require(out_t.size() == g.nodes() * nt * 9, "output size does not match the grid");
        require(ntheta >= 1 && ntheta <= 256, "ntheta must be in 1..256");
        require(points_per_width > 0, "points_per_width must be > 0");
        nb::gil_scoped_release rel;
        cg::deposit_segments_rz(g, k, ns, a.data(), b.data(), nt, nt ? ten.data() : nullptr,
                                out_t.data(), ntheta, points_per_width, nthreads);
      },
      "dr"_a, "zlo"_a, "dz"_a, "nr"_a, "nz"_a, "type"_a, "width"_a, "cutoff"_a, "a"_a, "b"_a, "ten"_a,
      "out_t"_a, "ntheta"_a = 16, "points_per_width"_a = 1.5, "nthreads"_a = 0);

  m.def(
      "deposit_segments_rz_ring",
      [](double dr, double zlo, double dz, long nr, long nz, double w, CArr a, CArr b, CArr ten, MArr out_t,
         double window, double points_per_width, int nthreads) {
        cg::RZGrid g = make_rz(dr, zlo, dz, nr, nz);
        const size_t ns = rows(a);
        require(w > 0, "width must be > 0");
        require(a.ndim() == 2 && a.shape(1) == 3 && b.size() == 3 * ns, "segment ends must be (n, 3)");
        require(ten.size() == 9 * ns, "tensors must be (n, 9)");
        require(out_t.size() == g.nodes() * 9, "output size does not match the grid");
        require(window > 0 && points_per_width > 0, "window and points_per_width must be > 0");
        nb::gil_scoped_release rel;
        cg::deposit_segments_rz_ring(g, w, ns, a.data(), b.data(), ns ? ten.data() : nullptr, out_t.data(),
                                     window, points_per_width, nthreads);
      },
      "dr"_a, "zlo"_a, "dz"_a, "nr"_a, "nz"_a, "width"_a, "a"_a, "b"_a, "ten"_a, "out_t"_a,
      "window"_a = 6.0, "points_per_width"_a = 2.0, "nthreads"_a = 0,
      "Contact-stress segments on an (r, z) grid with the azimuthally averaged untruncated Gaussian "
      "(closed form in theta, Gauss-Legendre along the segment).");

  m.def("ring_points", &cg::ring_points, "length"_a, "width"_a, "points_per_width"_a);

  m.def(
      "bessel_ie_table",
      [](CArr x, MArr out) {
        require(out.size() == 3 * x.size(), "out must be (n, 3)");
        cg::bessel_ie_table(x.size(), x.data(), out.data());
      },
      "x"_a, "out"_a, "(I0e, I1e, I1e/x) from the ring method's interpolation table");
}
