# Fuzzing (issue 13, part 3). Five targets, each a LLVMFuzzerTestOneInput:
#   waypoints  the waypoint CSV reader          (fuzz_waypoints.cpp)
#   urdf       the URDF loader                  (fuzz_urdf.cpp)
#   c_api      C entry points taking arrays and structs: plan, sampling, allocate,
#              controller step, reference_from_sample (fuzz_c_api.cpp)
#   autopilot  the Autopilot's C events and ticks       (fuzz_autopilot.cpp)
#   lcm        the LCM bridge's decoders and validation (fuzz_lcm.cpp; when LCM is found)
# Always built: fuzz_replay_<target>, the target with replay_main.cpp and the normal
# compiler; ctest fuzz_replay_<target> feeds it every file of corpus/<target>/ (the seeds
# and every crash ever found, which `make fuzz` saves there as crash-*).
# With -DFLATRATE_BUILD_FUZZ=ON and clang (`make fuzz` configures build-fuzz so):
# fuzz_<target>, linked with -fsanitize=fuzzer,address,undefined.
option(FLATRATE_BUILD_FUZZ "Build the libFuzzer targets (clang; make fuzz)" OFF)

set(_fuzz_targets waypoints urdf c_api autopilot)
if(TARGET flatrate_lcm_messages)
  list(APPEND _fuzz_targets lcm)
endif()
set(_fuzz_c_api_sources ${PROJECT_SOURCE_DIR}/src/c_api.cpp ${PROJECT_SOURCE_DIR}/src/c_api_trajectory.cpp
  ${PROJECT_SOURCE_DIR}/src/c_api_vehicle.cpp ${PROJECT_SOURCE_DIR}/src/c_api_autopilot.cpp)

# The C ABI is compiled into its libFuzzer target (not linked as the shared library) so that
# the coverage instrumentation sees it. The replay links libflatrate_c: built with the same
# flags (and sanitizers, in the sanitizer build), and not compiled a second time.
function(_flatrate_fuzz_setup target name)
  target_link_libraries(${target} PRIVATE flatrate::flatrate flatrate::urdf)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  if(name MATCHES "^(c_api|autopilot)$" AND target MATCHES "^fuzz_replay_")
    target_link_libraries(${target} PRIVATE flatrate::c)
  elseif(name MATCHES "^(c_api|autopilot)$")
    target_sources(${target} PRIVATE ${_fuzz_c_api_sources})
    target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/src)
    target_compile_definitions(${target} PRIVATE FLATRATE_C_BUILDING FLATRATE_VERSION_STRING="fuzz")
  endif()
  if(name STREQUAL "lcm")  # compiled in, as the C ABI is: the plant library needs Simbody
    target_sources(${target} PRIVATE ${PROJECT_SOURCE_DIR}/plant/src/lcm_messages.cpp)
    target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/plant/include)
    target_link_libraries(${target} PRIVATE flatrate_lcm_messages)
  endif()
  flatrate_warnings(${target})
  flatrate_use_instances(${target})
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    # allocator.hpp uses & on bools on purpose (branch-free); clang's -Wall flags it.
    target_compile_options(${target} PRIVATE -Wno-bitwise-instead-of-logical)
  endif()
endfunction()

foreach(_t IN LISTS _fuzz_targets)
  add_executable(fuzz_replay_${_t} fuzz_${_t}.cpp replay_main.cpp)
  _flatrate_fuzz_setup(fuzz_replay_${_t} ${_t})
  add_test(NAME fuzz_replay_${_t} COMMAND fuzz_replay_${_t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${_t})
  set_tests_properties(fuzz_replay_${_t} PROPERTIES LABELS unit PASS_REGULAR_EXPRESSION "no property violated")
  if(FLATRATE_BUILD_FUZZ)
    if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
      message(FATAL_ERROR "FLATRATE_BUILD_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
    endif()
    add_executable(fuzz_${_t} fuzz_${_t}.cpp)
    _flatrate_fuzz_setup(fuzz_${_t} ${_t})
    target_link_options(fuzz_${_t} PRIVATE -fsanitize=fuzzer,address,undefined)
  endif()
endforeach()
