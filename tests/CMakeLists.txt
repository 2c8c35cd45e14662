# Tests, run by ctest. One tests/<area>/<header>_test.cpp per public header; each area
# has its own CMakeLists.txt (so areas can grow without touching each other).
find_package(GTest REQUIRED)
include(GoogleTest)

# Randomized tests read their case count from FLATRATE_TEST_CASES (default set per test).
# flatrate_add_gtest(<name> SOURCES <files...> [LIBS <targets...>] [SIMBODY])
# NOT_SANITIZED: left out of the sanitizer build (FLATRATE_SANITIZE, `make sanitize`): the
# long-compiling tests of pure fixed-size math and of the no-heap guarantees, whose code the
# sanitizers still see through the other tests (planner and solver through the C ABI, fuzz
# replay, flight and position-box tests). Keeps CI's second build short.
function(flatrate_add_gtest name)
  cmake_parse_arguments(ARG "SIMBODY;NOT_SANITIZED" "" "SOURCES;LIBS" ${ARGN})
  if(ARG_NOT_SANITIZED AND FLATRATE_SANITIZE)
    return()
  endif()
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE flatrate::flatrate GTest::gtest GTest::gtest_main ${ARG_LIBS})
  target_compile_definitions(${name} PRIVATE
    FLATRATE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    FLATRATE_MODELS_DIR="${PROJECT_SOURCE_DIR}/examples/models")
  flatrate_warnings(${name})
  flatrate_use_instances(${name})
  if(ARG_SIMBODY)
    flatrate_use_simbody(${name})
  endif()
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS unit)
endfunction()

# Issue 27 N14: the FireFly made physically impossible, for the tests of the entry points that
# load a vehicle: <dir>/firefly_impossible_inertia.urdf (the body's izz 0.0977 made 0.3977, 4.9x
# the sum of the other two principal moments) and <dir>/firefly_tiny_mass.urdf (every link 1e-300 kg).
function(flatrate_impossible_urdfs dir)
  file(READ ${PROJECT_SOURCE_DIR}/examples/models/firefly.urdf ff)
  string(REPLACE "izz=\"0.0977\"" "izz=\"0.3977\"" a "${ff}")
  file(WRITE ${dir}/firefly_impossible_inertia.urdf "${a}")
  string(REPLACE "<mass value=\"1.5\"/>" "<mass value=\"1e-300\"/>" b "${ff}")
  string(REPLACE "<mass value=\"0.005\"/>" "<mass value=\"1e-300\"/>" b "${b}")
  file(WRITE ${dir}/firefly_tiny_mass.urdf "${b}")
endfunction()

# FLATRATE_TEST_AREAS: the areas (subdirectories of tests/) to build and run; all when empty.
# CI's sanitizer pass takes the areas that read outside input (Makefile, SANITIZE_AREAS).
set(FLATRATE_TEST_AREAS "" CACHE STRING "Test areas (subdirectories of tests/) to build, e.g. c_api,fuzz; empty: all")
string(REPLACE "," ";" _flatrate_areas "${FLATRATE_TEST_AREAS}")
file(GLOB _flatrate_test_areas LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
set(_flatrate_known_areas "")
foreach(_area IN LISTS _flatrate_test_areas)
  if(IS_DIRECTORY ${_area} AND EXISTS ${_area}/CMakeLists.txt)
    get_filename_component(_name ${_area} NAME)
    list(APPEND _flatrate_known_areas ${_name})
    if(NOT _name STREQUAL "consumer")  # the consumer is its own project, built by a test
      if((_name STREQUAL "plant" OR _name STREQUAL "flight" OR _name STREQUAL "sim_api" OR _name STREQUAL "lcm") AND NOT FLATRATE_BUILD_PLANT)
        continue()
      endif()
      if(_flatrate_areas AND NOT _name IN_LIST _flatrate_areas)
        continue()
      endif()
      add_subdirectory(${_name})
    endif()
  endif()
endforeach()
foreach(_name IN LISTS _flatrate_areas)
  if(NOT _name IN_LIST _flatrate_known_areas)
    message(FATAL_ERROR "FLATRATE_TEST_AREAS: no test area '${_name}' (known: ${_flatrate_known_areas})")
  endif()
endforeach()

if(NOT _flatrate_areas OR "consumer" IN_LIST _flatrate_areas)
  # The installed package must serve a consumer that has only Eigen: install this build into
  # a scratch prefix, then configure and build tests/consumer against it alone.
  add_test(NAME consumer_find_package
    COMMAND ${CMAKE_COMMAND}
      -DFLATRATE_BUILD_DIR=${PROJECT_BINARY_DIR}
      -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
      -DGENERATOR=${CMAKE_GENERATOR}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
  set_tests_properties(consumer_find_package PROPERTIES LABELS integration TIMEOUT 600)
endif()
