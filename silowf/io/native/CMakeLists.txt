# io: native dump-row parser and frame scanner (C++17, std::thread; no Python) + thin nanobind module silowf.io._rows.
add_library(rows_core STATIC src/rows.cpp src/frames.cpp)
target_include_directories(rows_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_features(rows_core PUBLIC cxx_std_17)
set_target_properties(rows_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Portable optimisation only (no -march): the parser is branchy scalar code, not vectorised.
target_compile_options(rows_core PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-O3 -Wall -Wextra>)
find_package(Threads REQUIRED)
target_link_libraries(rows_core PUBLIC Threads::Threads)

nanobind_add_module(_rows NB_STATIC src/bindings.cpp)
target_compile_options(_rows PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-O3>)
target_link_libraries(_rows PRIVATE rows_core)
install(TARGETS _rows LIBRARY DESTINATION silowf/io)
