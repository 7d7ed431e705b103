cmake_minimum_required(VERSION 3.18...3.31)
project(silowf_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)

# Native cores: each directory builds a C++ library free of Python plus a thin nanobind module.
# The dump-row parser is always built (every dump read needs it); the cores can be chosen.
add_subdirectory(silowf/io/native)
set(SILOWF_COMPONENTS "cg;reference" CACHE STRING "native components to build (cg, reference)")
if("cg" IN_LIST SILOWF_COMPONENTS)
  add_subdirectory(cg)
endif()
if("reference" IN_LIST SILOWF_COMPONENTS)
  add_subdirectory(silowf/reference)
endif()

# Deck templates travel inside the installed package (the source tree uses ./templates directly).
install(DIRECTORY templates/ DESTINATION silowf/templates)
