// cg native core: which instruction-set variant of the hot kernels runs (see numerics.hpp).
#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>

#include "numerics.hpp"

namespace cg {

namespace {

Isa detect() {
#if CG_HAVE_ISA_VARIANTS
  __builtin_cpu_init();
  if (__builtin_cpu_supports("x86-64-v4")) return Isa::Avx512;  // also checks that the OS saves the state
  if (__builtin_cpu_supports("x86-64-v3")) return Isa::Avx2;
#endif
  return Isa::Baseline;
}

struct EnvChoice {
  const char* value = "";
  bool ok = true;
  Isa isa = Isa::Baseline;
  bool is_auto = true;
  EnvChoice() {
    const char* v = std::getenv("SILOWF_CG_ISA");
    if (v) value = v;
    ok = parse_isa(value, isa, is_auto);
    if (!ok) is_auto = true;
  }
};

const EnvChoice& env_choice() {
  static const EnvChoice e;
  return e;
}

std::atomic<int>& current() {
  static std::atomic<int> c{int(env_choice().is_auto ? best_isa() : std::min(env_choice().isa, best_isa()))};
  return c;
}

}  // namespace

Isa best_isa() {
  static const Isa b = detect();
  return b;
}

Isa active_isa() { return Isa(current().load(std::memory_order_relaxed)); }

Isa set_isa(Isa want) {
  const Isa got = std::min(want, best_isa());
  current().store(int(got), std::memory_order_relaxed);
  return got;
}

const char* isa_name(Isa isa) {
  switch (isa) {
    case Isa::Avx512:
      return "avx512";
    case Isa::Avx2:
      return "avx2";
    default:
      return "baseline";
  }
}

bool parse_isa(const char* s, Isa& out, bool& is_auto) {
  is_auto = false;
  if (!s || !*s || !std::strcmp(s, "auto")) {
    is_auto = true;
    out = best_isa();
    return true;
  }
  for (Isa i : {Isa::Avx512, Isa::Avx2, Isa::Baseline})
    if (!std::strcmp(s, isa_name(i))) {
      out = i;
      return true;
    }
  return false;
}

const char* isa_env_value() { return env_choice().value; }
bool isa_env_ok() { return env_choice().ok; }

}  // namespace cg
