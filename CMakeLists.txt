# Celeris — coupled Eulerian-Lagrangian shock physics (see README.md and docs/).
cmake_minimum_required(VERSION 3.22)
project(celeris VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(CELERIS_WERROR "Treat compiler warnings as errors (CI)" OFF)
option(CELERIS_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(CELERIS_NATIVE "Tune for the build machine (-march=native)" ON)
option(CELERIS_TESTS "Build the tests" ON)

add_compile_options(-Wall -Wextra)
if(CELERIS_WERROR)
  add_compile_options(-Werror)
endif()
if(CELERIS_NATIVE)
  add_compile_options(-march=native)
else()
  # the coupler's 4-double vector helpers are inline and internal: GCC's note that passing them
  # by value without AVX changes the ABI does not concern us (it broke -Werror without native)
  add_compile_options(-Wno-psabi)
endif()
if(CELERIS_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

# --- dependencies: each names the Debian package that provides it -------------------------------
include(cmake/CelerisDeps.cmake)

include_directories(${CMAKE_SOURCE_DIR})   # includes read "core/scene.hpp", "solvers/euler/..."

add_subdirectory(core)
add_subdirectory(adapters)
add_subdirectory(coupler)
add_subdirectory(solvers/euler)
add_subdirectory(solvers/lagrange)
add_subdirectory(python)
if(CELERIS_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
add_subdirectory(benchmarks)
