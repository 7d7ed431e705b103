// cg native core: small numerical helpers shared by the deposition kernels and the explicit instruction-set
// dispatch of the hot loops (no Python dependency).
#pragma once
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

// Hot kernels are compiled three times in the same translation unit: for AVX-512 (x86-64-v4), AVX2/FMA
// (x86-64-v3) and baseline x86-64 (SSE2), and the variant is picked at run time through a function pointer
// (cg::active_isa(): the best the CPU has, or the one forced by SILOWF_CG_ISA=avx512|avx2|baseline, or
// cg::set_isa).  The build stays portable (no -march).  Each variant is a thin wrapper around an always-inline
// body (CG_ISA_VARIANTS), so everything the body inlines is compiled for the wrapper's instruction set.
// Results may differ between the variants in the last bits (FMA contraction, vector widths).
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define CG_HAVE_ISA_VARIANTS 1
#define CG_TARGET_AVX512 __attribute__((target("arch=x86-64-v4")))
#define CG_TARGET_AVX2 __attribute__((target("arch=x86-64-v3")))
#else
#define CG_HAVE_ISA_VARIANTS 0
#define CG_TARGET_AVX512
#define CG_TARGET_AVX2
#endif
#define CG_INLINE inline __attribute__((always_inline))

namespace cg {

// Instruction-set paths of the hot kernels, ordered (a CPU that runs one runs the ones below it).
enum class Isa : int { Baseline = 0, Avx2 = 1, Avx512 = 2 };
Isa active_isa();                 // the path the kernels take now
Isa best_isa();                   // the best path this CPU (and build) supports
Isa set_isa(Isa want);            // force a path (clamped to best_isa()); returns the path taken
const char* isa_name(Isa isa);    // "avx512", "avx2", "baseline"
bool parse_isa(const char* s, Isa& out, bool& is_auto);  // also accepts "auto" / "" (is_auto = true)
// SILOWF_CG_ISA as read at start-up: the value ("" if unset) and whether it was understood.
const char* isa_env_value();
bool isa_env_ok();

// Defines name_avx512, name_avx2 and name_baseline, each `ret name_X params { return name_impl args; }`
// compiled for its instruction set, and name_for(isa), the variant's address.
#define CG_ISA_VARIANTS(ret, name, params, args)                                                          \
  CG_TARGET_AVX512 ret name##_avx512 params { return name##_impl args; }                                  \
  CG_TARGET_AVX2 ret name##_avx2 params { return name##_impl args; }                                      \
  ret name##_baseline params { return name##_impl args; }                                                 \
  inline auto name##_for(::cg::Isa isa) {                                                                 \
    return isa == ::cg::Isa::Avx512 ? &name##_avx512 : isa == ::cg::Isa::Avx2 ? &name##_avx2 : &name##_baseline; \
  }

// The same for a body templated on its vector width in doubles: name_impl<8> (AVX-512), <4> (AVX2), <2>.
#define CG_ISA_VARIANTS_LANES(ret, name, params, args)                                                    \
  CG_TARGET_AVX512 ret name##_avx512 params { return name##_impl<8> args; }                               \
  CG_TARGET_AVX2 ret name##_avx2 params { return name##_impl<4> args; }                                   \
  ret name##_baseline params { return name##_impl<2> args; }                                              \
  inline auto name##_for(::cg::Isa isa) {                                                                 \
    return isa == ::cg::Isa::Avx512 ? &name##_avx512 : isa == ::cg::Isa::Avx2 ? &name##_avx2 : &name##_baseline; \
  }

// True when the three coordinates x[0..2] are all finite (items with NaN/inf positions are skipped).
inline bool finite3(const double* x) { return std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]); }

// e^x for |x| < 700, to about 4 ulp, branch-free (loops over it vectorise): x = k ln 2 + r, |r| <= ln(2)/2
// (Cody-Waite: k ln2_hi exact), e^r by its Taylor polynomial of degree 13 (truncation < 5e-18 relative), 2^k
// from the exponent bits.
CG_INLINE double exp_branchfree(double x) {
  constexpr double shift = 0x1.8p52;  // adding it rounds to an integer, kept in the low mantissa bits
  const double ks = x * M_LOG2E + shift, kf = ks - shift;
  const double r = (x - kf * 0x1.62e42fee00000p-1) - kf * 0x1.a39ef35793c76p-33;  // ln 2 = hi + lo
  double p = 1.0 / 6227020800.0;  // 1/13!
  double inv_fact = p;
  for (int m = 13; m >= 1; --m) {
    inv_fact *= m;  // 1/(m-1)!
    p = p * r + inv_fact;
  }
  uint64_t kb, sb;
  std::memcpy(&kb, &ks, sizeof kb);
  std::memcpy(&sb, &shift, sizeof sb);
  const uint64_t bits = (kb - sb + 1023) << 52;
  double scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

// v[i] = exp(-(x0 + i h)^2 c), i = 0..n-1, by the Gaussian recurrence (3 exps, then 2 multiplies a node;
// relative error ~n^2 ulp).
inline void gauss_row(double x0, double h, double c, long n, double* v) {
  if (n <= 0) return;
  double e = std::exp(-x0 * x0 * c);
  double q = std::exp(-(2.0 * x0 * h + h * h) * c);
  const double qq = std::exp(-2.0 * h * h * c);
  for (long i = 0; i < n; ++i) {
    v[i] = e;
    e *= q;
    q *= qq;
  }
}

// out[node * nc + c] += sum over the per-thread component-major buffers (in thread order: deterministic) of
// bufs[t][(c0 + c) * nodes + node], c = 0..nc-1; parallel over nodes.
inline void reduce_transposed(const std::vector<std::vector<double>>& bufs, size_t c0, size_t nc, size_t nodes,
                              double* out, int nthreads) {
  const long NN = static_cast<long>(nodes);
#pragma omp parallel for schedule(static) num_threads(nthreads)
  for (long n = 0; n < NN; ++n)
    for (size_t c = 0; c < nc; ++c) {
      double v = out[size_t(n) * nc + c];
      for (const auto& b : bufs) v += b[(c0 + c) * nodes + size_t(n)];
      out[size_t(n) * nc + c] = v;
    }
}

}  // namespace cg
