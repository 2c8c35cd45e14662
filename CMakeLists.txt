cmake_minimum_required(VERSION 3.18)
project(flatrate VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Inversion-based direct position control and trajectory following for multicopters")

# --- language and build type ------------------------------------------------------------
# C++17 everywhere: Debian's Simbody 3.7 headers fail under C++20 (DESIGN.md 4.6). The
# core headers are also tested under C++20 by a dedicated test target.
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_C_STANDARD 11)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Release is -O2 (not CMake's default -O3): the flight code is measured at -O2.
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "" FORCE)
set(CMAKE_C_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "" FORCE)
set(CMAKE_CXX_VISIBILITY_PRESET hidden)
set(CMAKE_VISIBILITY_INLINES_HIDDEN ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# --- options ----------------------------------------------------------------------------
option(FLATRATE_BUILD_PLANT "Build the Simbody plant and the LCM bridge (flatrate::plant)" ON)
option(FLATRATE_BUILD_EXAMPLES "Build the example programs" ON)
option(FLATRATE_BUILD_TESTS "Build the tests (GoogleTest, run by ctest)" ON)
option(FLATRATE_BUILD_BENCH "Build the benchmarks (Google Benchmark)" OFF)
set(FLATRATE_SANITIZE "" CACHE STRING "Sanitizers for the whole build, e.g. address,undefined")

if(FLATRATE_SANITIZE)
  add_compile_options(-fsanitize=${FLATRATE_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  # No forced unrolling in the solver under any sanitizer (reduced.hpp: it multiplied the
  # instrumented compile time of the solver's instances many times over).
  add_compile_definitions(FLATRATE_UNROLL=)
  add_link_options(-fsanitize=${FLATRATE_SANITIZE})
endif()

# Warnings as errors for the project's own code. Dependencies come in through imported
# targets, whose include directories CMake marks as SYSTEM, so their warnings stay out.
# -Wno-psabi: GCC's note that passing std::complex<float> changed ABI in GCC 4.4 is about
# compilers older than anything that builds C++17, and it drowns real diagnostics.
# Under the sanitizers (FLATRATE_SANITIZE, `make sanitize`) the warnings stay on but are not
# errors: the instrumentation makes GCC's flow-based warnings (-Warray-bounds,
# -Wmaybe-uninitialized, -Wstringop-overflow) fire on correct code, as GCC's manual warns
# (CI failed once on a -Warray-bounds in box_least_squares.hpp that -O2 alone does not
# raise). The normal build, which `make test` runs first, keeps -Werror.
function(flatrate_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror -Wno-psabi)
  if(FLATRATE_SANITIZE)
    target_compile_options(${target} PRIVATE -Wno-error)
  endif()
endfunction()

# Every file that includes Simbody headers must be compiled with NDEBUG undefined: Debian's
# Simbody 3.7 was built without NDEBUG and mixing the two crashes (DESIGN.md 4.6). The
# -UNDEBUG comes after CMAKE_CXX_FLAGS_RELEASE's -DNDEBUG on the command line, so it wins
# in Release builds too.
function(flatrate_use_simbody target)
  target_link_libraries(${target} PRIVATE ${Simbody_LIBRARIES})
  target_compile_options(${target} PRIVATE -UNDEBUG)
endfunction()

# --- dependencies -------------------------------------------------------------------------
find_package(Eigen3 3.3 REQUIRED NO_MODULE)

# --- core: header-only, Eigen only --------------------------------------------------------
add_library(flatrate INTERFACE)
add_library(flatrate::flatrate ALIAS flatrate)
target_include_directories(flatrate INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(flatrate INTERFACE Eigen3::Eigen)
target_compile_features(flatrate INTERFACE cxx_std_17)

# --- explicit instances (build time only) ----------------------------------------------------
# The planner and the solver for N = 7, 9, 11 in double are compiled once here; a target
# that calls flatrate_use_instances() takes them from these objects (FLATRATE_EXTERN_TEMPLATES:
# extern template declarations at the end of solver.hpp and planner.hpp) instead of
# instantiating them in each of its translation units, where each cost up to a few minutes
# of GCC time. Nothing changes for header-only users, who do not define the macro. The
# objects go into each target (an executable, or a library's archive or shared object), so
# that no installed library depends on one that is not installed. One file per order, so
# that the three (the longest steps of the build) compile in parallel.
add_library(flatrate_instances OBJECT
  src/instances/trajectory_7.cpp src/instances/trajectory_9.cpp src/instances/trajectory_11.cpp)
target_link_libraries(flatrate_instances PRIVATE flatrate::flatrate)
flatrate_warnings(flatrate_instances)
function(flatrate_use_instances target)
  target_sources(${target} PRIVATE $<TARGET_OBJECTS:flatrate_instances>)
  target_compile_definitions(${target} PRIVATE FLATRATE_EXTERN_TEMPLATES)
endfunction()

# --- compiled parts (src/) ----------------------------------------------------------------
add_subdirectory(src)

# --- LCM messages (plant/lcm/*.lcm, generated with lcm-gen) -------------------------------
# Required by the plant (the bridge); without the plant they are built when LCM is found,
# for the decoders' fuzz target.
if(FLATRATE_BUILD_PLANT)
  find_package(LCM REQUIRED)
else()
  find_package(LCM QUIET)
endif()
if(LCM_FOUND)
  add_subdirectory(plant/lcm)
endif()

# --- plant (Simbody, LCM) -----------------------------------------------------------------
if(FLATRATE_BUILD_PLANT)
  add_subdirectory(plant)
endif()

if(FLATRATE_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()

if(FLATRATE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(FLATRATE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# --- install and package config -----------------------------------------------------------
set(FLATRATE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/flatrate)
install(DIRECTORY include/flatrate DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS flatrate EXPORT flatrateTargets)
install(EXPORT flatrateTargets NAMESPACE flatrate:: DESTINATION ${FLATRATE_CMAKE_DIR})
foreach(component IN LISTS FLATRATE_EXPORTED_COMPONENTS)
  install(EXPORT flatrate-${component}Targets NAMESPACE flatrate:: DESTINATION ${FLATRATE_CMAKE_DIR})
endforeach()
configure_package_config_file(cmake/flatrateConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/flatrateConfig.cmake
  INSTALL_DESTINATION ${FLATRATE_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/flatrateConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES
  ${CMAKE_CURRENT_BINARY_DIR}/flatrateConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/flatrateConfigVersion.cmake
  cmake/FindLCM.cmake
  DESTINATION ${FLATRATE_CMAKE_DIR})

# --- the Python wheel (pyproject.toml, scikit-build-core; docs/python.md) -------------------
# Component `python`, installed only when asked for by name (EXCLUDE_FROM_ALL: a plain
# `cmake --install` never puts these in <prefix>/flatrate). Destinations are relative to the
# wheel's platlib, so everything lands inside the package: flatrate/lib holds the two C
# libraries, flatrate/bin the command-line programs (run through flatrate._cli's console
# scripts), flatrate/models the URDF vehicles, and the LCM message types join the package.
# $ORIGIN-relative RPATHs: the package finds its own libraries wherever it is installed.
set(FLATRATE_PY_TARGETS flatrate_c)
if(TARGET flatrate_sim)
  list(APPEND FLATRATE_PY_TARGETS flatrate_sim)
endif()
set_target_properties(${FLATRATE_PY_TARGETS} PROPERTIES INSTALL_RPATH "$ORIGIN")
install(TARGETS ${FLATRATE_PY_TARGETS} LIBRARY DESTINATION flatrate/lib NAMELINK_SKIP
  COMPONENT python EXCLUDE_FROM_ALL)
set(FLATRATE_PY_PROGRAMS "")
foreach(name fly sim autopilot plan vehicle identify)
  if(TARGET flatrate-${name})
    list(APPEND FLATRATE_PY_PROGRAMS flatrate-${name})
  endif()
endforeach()
if(FLATRATE_PY_PROGRAMS)
  set_target_properties(${FLATRATE_PY_PROGRAMS} PROPERTIES INSTALL_RPATH "$ORIGIN/../lib")
  install(TARGETS ${FLATRATE_PY_PROGRAMS} RUNTIME DESTINATION flatrate/bin COMPONENT python EXCLUDE_FROM_ALL)
endif()
install(DIRECTORY examples/models/ DESTINATION flatrate/models COMPONENT python EXCLUDE_FROM_ALL
  FILES_MATCHING PATTERN "*.urdf")
if(DEFINED FLATRATE_LCM_PYTHON_DIR)
  # lcm-gen's own flatrate/__init__.py would replace the package's: only the types.
  install(DIRECTORY ${FLATRATE_LCM_PYTHON_DIR}/flatrate/ DESTINATION flatrate COMPONENT python
    EXCLUDE_FROM_ALL FILES_MATCHING PATTERN "*_t.py")
endif()
