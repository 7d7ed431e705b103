# cg: native coarse-graining core (C++17, OpenMP; no Python) + thin nanobind module cg._core.
add_library(cg_core STATIC src/deposit.cpp src/ring.cpp src/isa.cpp)
target_include_directories(cg_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_features(cg_core PUBLIC cxx_std_17)
set_target_properties(cg_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Portable optimisation only (no -march): wheels/CI machines may differ from the build machine.  The hot
# kernels carry their own AVX-512 / AVX2 variants (target attributes, run-time dispatch: src/numerics.hpp).
# -fno-trapping-math: no FP exception is relied on, so masked (if-converted) loops vectorise on AVX2 too, which
# has no masked arithmetic (value-safe: unlike -ffast-math it changes no result).
target_compile_options(cg_core PRIVATE -O3 -fno-math-errno -fno-trapping-math)
target_link_libraries(cg_core PUBLIC OpenMP::OpenMP_CXX)

nanobind_add_module(_core NB_STATIC src/bindings.cpp)
target_compile_options(_core PRIVATE -O3)
target_link_libraries(_core PRIVATE cg_core)
install(TARGETS _core LIBRARY DESTINATION cg)
