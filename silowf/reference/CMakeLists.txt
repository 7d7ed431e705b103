# Reference spherocylinder DEM: a C++17 core library free of Python + a thin nanobind module.
add_library(refstep_core STATIC src/engine.cpp)
target_include_directories(refstep_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_features(refstep_core PUBLIC cxx_std_17)
set_target_properties(refstep_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# -O3 without -march=native (the CI machine may differ); keep IEEE semantics (no -ffast-math) and no FMA
# contraction (-ffp-contract=off): a build for any instruction set steps the same trajectories bit for bit.
target_compile_options(refstep_core PRIVATE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-O3 -fno-math-errno -ffp-contract=off -Wall -Wextra>)
target_link_libraries(refstep_core PUBLIC OpenMP::OpenMP_CXX)

# NOSTRIP: keep the symbols (perf attributes the time to functions; ~100 kB)
nanobind_add_module(_refstep NB_STATIC NOSTRIP src/bindings.cpp)
target_compile_options(_refstep PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-O3>)
target_link_libraries(_refstep PRIVATE refstep_core)
install(TARGETS _refstep LIBRARY DESTINATION silowf/reference)
