// cg native core: coarse-graining kernels (no Python dependency).
//
// All kernels are radial, compactly supported on |d| < rc and normalised so that the 3D integral of
// the *truncated* function is exactly 1:
//   gaussian          phi = exp(-d^2/2w^2) / A,                 A  = (2 pi w^2)^{3/2} P3(c), c = rc/w
//   shifted_gaussian  phi = (exp(-d^2/2w^2) - exp(-c^2/2)) / A', A' = A - exp(-c^2/2) 4/3 pi rc^3
//   lucy              phi = 105/(16 pi rc^3) (1 + 3q)(1 - q)^3,  q = d/rc
// psi(a, b; r) = int_0^1 phi(r - a - s (b - a)) ds is the exact line integral of the same truncated
// kernel ("clip then integrate": the segment is clipped to the cutoff sphere around r, then the
// integral along the clipped part is done in closed form: erf for the Gaussians, polynomial + asinh
// for Lucy).
#pragma once
#include <cmath>
#include <stdexcept>

namespace cg {

enum class KernelType : int { Gaussian = 0, ShiftedGaussian = 1, Lucy = 2 };

struct Kernel {
  KernelType type = KernelType::Gaussian;
  double w = 1.0;       // Gaussian width (standard deviation per axis); for Lucy only used via rc
  double rc = 4.0;      // cutoff radius
  double rc2 = 16.0;
  double inv2w2 = 0.5;  // 1/(2 w^2)
  double norm = 1.0;    // 1/A (A: normalisation of the truncated kernel)
  double shift = 0.0;   // exp(-c^2/2) for shifted_gaussian, else 0

  static Kernel make(int type, double width, double cutoff) {
    if (!(width > 0) || !(cutoff > 0)) throw std::invalid_argument("kernel width and cutoff must be > 0");
    Kernel k;
    k.type = static_cast<KernelType>(type);
    k.w = width;
    k.rc = cutoff;
    k.rc2 = cutoff * cutoff;
    k.inv2w2 = 1.0 / (2.0 * width * width);
    const double c = cutoff / width;
    const double pi = M_PI;
    const double A = std::pow(2.0 * pi * width * width, 1.5) *
                     (std::erf(c / std::sqrt(2.0)) - std::sqrt(2.0 / pi) * c * std::exp(-0.5 * c * c));
    switch (k.type) {
      case KernelType::Gaussian:
        k.norm = 1.0 / A;
        k.shift = 0.0;
        break;
      case KernelType::ShiftedGaussian:
        k.shift = std::exp(-0.5 * c * c);
        k.norm = 1.0 / (A - k.shift * 4.0 / 3.0 * pi * cutoff * cutoff * cutoff);
        break;
      case KernelType::Lucy:
        k.norm = 105.0 / (16.0 * pi * cutoff * cutoff * cutoff);
        k.shift = 0.0;
        break;
      default:
        throw std::invalid_argument("unknown kernel type");
    }
    return k;
  }

  // Kernel value at squared distance d2.
  inline double value(double d2) const {
    if (d2 >= rc2) return 0.0;
    switch (type) {
      case KernelType::Gaussian:
        return norm * std::exp(-d2 * inv2w2);
      case KernelType::ShiftedGaussian:
        return norm * (std::exp(-d2 * inv2w2) - shift);
      default: {
        const double q = std::sqrt(d2) / rc;
        const double m = 1.0 - q;
        return norm * (1.0 + 3.0 * q) * m * m * m;
      }
    }
  }

  // g(d2) such that grad phi(d) = d * g(d2) (gradient with respect to the field point).
  inline double grad_factor(double d2) const {
    if (d2 >= rc2) return 0.0;
    switch (type) {
      case KernelType::Gaussian:
      case KernelType::ShiftedGaussian:
        return -2.0 * inv2w2 * norm * std::exp(-d2 * inv2w2);
      default: {
        const double q = std::sqrt(d2) / rc;
        const double m = 1.0 - q;
        return -12.0 * norm * m * m / rc2;
      }
    }
  }

  // Primitive in x of phi(sqrt(t2 + x^2)) (inside the cutoff) for the line integral.
  inline double lucy_primitive(double t2, double x) const {
    // phi = norm (1 - 6 q^2 + 8 q^3 - 3 q^4), q^2 = (t2 + x^2)/rc2
    const double x2 = x * x;
    const double i2 = (t2 * x + x2 * x / 3.0) / rc2;
    const double i4 = (t2 * t2 * x + 2.0 * t2 * x2 * x / 3.0 + x2 * x2 * x / 5.0) / (rc2 * rc2);
    const double s = std::sqrt(t2 + x2);
    double f3 = x * (2.0 * x2 + 5.0 * t2) * s / 8.0;
    if (t2 > 0.0) {
      const double t = std::sqrt(t2);
      f3 += 3.0 * t2 * t2 / 8.0 * std::asinh(x / t);
    }
    const double i3 = f3 / (rc2 * rc);
    return norm * (x - 6.0 * i2 + 8.0 * i3 - 3.0 * i4);
  }

  // Line integral psi = int_0^1 phi(r - (a + s (b - a))) ds.  p = r - a, e = b - a.
  inline double psi(const double p[3], const double e[3]) const {
    const double B2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    const double p2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
    if (B2 < 1e-12 * w * w) {
      // segment shorter than 1e-6 w: the erf difference cancels catastrophically; the midpoint rule is
      // exact to O(B^2 / 24 w^2) < 1e-13 relative here
      const double m[3] = {p[0] - 0.5 * e[0], p[1] - 0.5 * e[1], p[2] - 0.5 * e[2]};
      return value(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]);
    }
    const double B = std::sqrt(B2);
    const double u = (p[0] * e[0] + p[1] * e[1] + p[2] * e[2]) / B;  // foot point along the line
    double t2 = p2 - u * u;
    if (t2 < 0.0) t2 = 0.0;
    if (t2 >= rc2) return 0.0;
    const double q = std::sqrt(rc2 - t2);
    // clipped range of the line coordinate x = s B - u, s in [0, 1]
    const double x0 = std::fmax(-u, -q);
    const double x1 = std::fmin(B - u, q);
    if (x1 <= x0) return 0.0;
    if (type == KernelType::Lucy) {
      return (lucy_primitive(t2, x1) - lucy_primitive(t2, x0)) / B;
    }
    const double k = 1.0 / std::sqrt(2.0 * w * w);  // = sqrt(inv2w2)
    const double a0 = x0 * k, a1 = x1 * k;
    double d;
    if (a0 > 0.0)
      d = std::erfc(a0) - std::erfc(a1);
    else if (a1 < 0.0)
      d = std::erfc(-a1) - std::erfc(-a0);
    else
      d = std::erf(a1) - std::erf(a0);
    double res = norm * std::exp(-t2 * inv2w2) * (w * std::sqrt(M_PI / 2.0) / B) * d;
    if (type == KernelType::ShiftedGaussian) res -= norm * shift * (x1 - x0) / B;
    return res;
  }
};

}  // namespace cg
