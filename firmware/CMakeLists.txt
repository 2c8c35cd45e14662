# flatrate firmware replay (issue 23 part 7; docs/embedded.md): the onboard stack on recorded
# flights, for a Cortex-M4F (with cmake/arm-none-eabi-cortex-m4f.cmake) or for the host (without).
# Standalone: needs only the compiler and Eigen's headers, not the project's build.
#   make firmware-check        (everything: scripts/firmware-check)
cmake_minimum_required(VERSION 3.16)
project(flatrate_firmware CXX ASM)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# on: -ffp-contract=fast (the compiler may fuse a*b+c into one FMA: VFMA on the M4F);
# off: -ffp-contract=off (every product rounded: bit-identical to the host float build).
set(FW_FP_CONTRACT off CACHE STRING "floating-point contraction: off or fast")
set(EIGEN3_INCLUDE_DIR /usr/include/eigen3 CACHE PATH "Eigen's headers")

# on: sinf, cosf, sincosf, atan2f from portable_math.cpp in both builds (the same bits on both);
# off: the C library's (newlib's on the target, glibc's on the host: they differ in the last bit).
option(FW_PORTABLE_MATH "link portable_math.cpp's float sin/cos/atan2 into both builds" ON)

# Optimization level: -O2 (the measured default) or -Os (smaller code, more instructions;
# docs/embedded.md has both).
set(FW_OPT -O2 CACHE STRING "optimization level: -O2 or -Os")

# The same language flags on both builds (the host's must not differ in what the code means).
# FLATRATE_BASELINES=0: the firmware flies the inversion controller only (outer_loop.hpp).
# FLATRATE_NO_PRINTF: make_error and Message::set format with flatrate's own formatter (status.hpp),
# not newlib's printf family (3 KB of code with malloc behind it).
# FLATRATE_ROTOR_CAPACITY=6: the replay flies a quadrotor and a hexacopter; the runtime-sized
# types (the geometry, the Autopilot's control chain) hold 6 rotors, not 16 (rotor_geometry.hpp):
# 1.1 KB less code, 2.7 KB less RAM per autopilot, the allocation's stack frames for 6 rotors.
# -fno-partial-inlining -fno-schedule-insns2: smaller code (1.1 KB) at no cost in instructions;
# --param=early-inlining-insns=3 (GCC's -O2 default 6): the early inliner takes fewer of Eigen's
# small wrappers before the IPA inliner weighs them with the whole program in view (2.6 KB less,
# about 400 more instructions per 1 kHz loop; bench/README.md, the .text table). None of them
# changes what is computed.
set(FW_FLAGS ${FW_OPT} -DFLATRATE_ROTOR_CAPACITY=6 -fno-partial-inlining -fno-schedule-insns2 --param=early-inlining-insns=3 -DNDEBUG -DFLATRATE_BASELINES=0 -DFLATRATE_NO_PRINTF -ffp-contract=${FW_FP_CONTRACT} -fno-math-errno -fno-exceptions -fno-rtti -Wall -Wextra)
set(CMAKE_CXX_FLAGS_RELEASE "")

# Which time the Autopilot's API takes (api_time.hpp): integer microseconds (flatrate::Time) once
# on_imu takes one, double seconds before. Re-checked whenever autopilot.hpp changes.
set(FW_FLATRATE_INCLUDE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../include CACHE PATH "flatrate's headers (default: this tree's)")
set(FW_AUTOPILOT_HEADER ${FW_FLATRATE_INCLUDE_DIR}/flatrate/autopilot/autopilot.hpp)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${FW_AUTOPILOT_HEADER})
file(STRINGS ${FW_AUTOPILOT_HEADER} fw_time_api REGEX "on_imu\\([ ]*(flatrate::)?Time[ ,)]")
if(fw_time_api)
  set(FW_INTEGER_TIME 1)
else()
  set(FW_INTEGER_TIME 0)
endif()
if(FW_INTEGER_TIME)
  message(STATUS "flatrate firmware: the Autopilot takes flatrate::Time (integer microseconds)")
else()
  message(STATUS "flatrate firmware: the Autopilot takes double seconds")
endif()

set(sources replay.cpp autopilot_calls.cpp data/blobs.S)
# The replay's own code (reading the records, the counters, printing) is not flatrate's and
# runs outside the measured calls: optimized for size (docs/embedded.md, the .text table).
set_source_files_properties(replay.cpp PROPERTIES COMPILE_OPTIONS -Os)
# The one file that includes flatrate (autopilot_calls.cpp) as a whole program: its functions
# but the entry points (externally_visible) are local to it, so GCC propagates "called only from
# cold code" (configure, hold, follow: FLATRATE_COLD) to the template instances behind them and
# optimizes those for size (constructors, validation, the vehicle model's derivation). No
# effect on what the code computes (bit-identical to the host, which is built the same way).
# Functions called once get inlined too: PoseEkf::update is kept out of line (pose_ekf.hpp) so
# that its two sizes' frames do not add up (4 432 B of static stack otherwise).
set_source_files_properties(autopilot_calls.cpp PROPERTIES COMPILE_OPTIONS -fwhole-program)
if(FW_PORTABLE_MATH)
  list(APPEND sources portable_math.cpp)
  # sinf, cosf, atan2f: called at configuration and once per fusion (quat_log), not per sample
  # in normal flight (quat_exp's series): for size (the same operations: bit-identical)
  set_source_files_properties(portable_math.cpp PROPERTIES COMPILE_OPTIONS -Os)
endif()
set(FW_TARGET OFF)
if(CMAKE_SYSTEM_PROCESSOR STREQUAL "arm")
  set(FW_TARGET ON)
endif()

function(fw_common target)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # The core as system headers: its warnings are the lead's (docs/embedded.md lists the ones arm32 shows).
  target_include_directories(${target} SYSTEM PRIVATE ${FW_FLATRATE_INCLUDE_DIR})
  target_include_directories(${target} SYSTEM PRIVATE ${EIGEN3_INCLUDE_DIR})
  target_compile_definitions(${target} PRIVATE FW_INTEGER_TIME=${FW_INTEGER_TIME})
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:${FW_FLAGS}>
                         $<$<COMPILE_LANGUAGE:ASM>:-Wa,-I${CMAKE_CURRENT_SOURCE_DIR}/data>)
  set_source_files_properties(data/blobs.S PROPERTIES OBJECT_DEPENDS
                              "${CMAKE_CURRENT_SOURCE_DIR}/data/firefly.bin;${CMAKE_CURRENT_SOURCE_DIR}/data/quad.bin")
endfunction()

if(FW_TARGET)
  # One set of objects, linked twice: the qemu map (run) and the STM32F405 map (must fit).
  add_library(fw_objects OBJECT ${sources} target/startup_m4.cpp target/platform_m4.cpp target/string_m4.cpp)
  # small strcmp and strlen in place of newlib's (string_m4.cpp): loops that must stay loops
  set_source_files_properties(target/string_m4.cpp PROPERTIES COMPILE_OPTIONS "-Os;-fno-builtin;-fno-tree-loop-distribute-patterns")
  fw_common(fw_objects)
  # -fstack-usage: per-function frames (.su) for scripts/firmware-static-check; -fcallgraph-info
  # is not used (GCC 12's output needs -flto-free single units to name callees across files).
  target_compile_options(fw_objects PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-fstack-usage>)
  # -g: call sites map to file:line, with their inlining, for the static check's report (no
  # effect on the code; about 40 % more compile time, so the check's second build goes without).
  option(FW_DEBUG_INFO "compile with -g (file:line of call sites for scripts/firmware-static-check)" ON)
  if(FW_DEBUG_INFO)
    target_compile_options(fw_objects PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-g>)
  endif()
  foreach(map mps2_an386 stm32f405)
    set(elf flatrate-fw-${map}.elf)
    add_executable(${elf} $<TARGET_OBJECTS:fw_objects>)
    set_target_properties(${elf} PROPERTIES LINKER_LANGUAGE CXX)
    target_link_options(${elf} PRIVATE -T${CMAKE_CURRENT_SOURCE_DIR}/linker/${map}.ld
                        -L${CMAKE_CURRENT_SOURCE_DIR}/linker -Wl,-Map=${CMAKE_CURRENT_BINARY_DIR}/${map}.map
                        -Wl,--print-memory-usage)
    set_target_properties(${elf} PROPERTIES LINK_DEPENDS
                          "${CMAKE_CURRENT_SOURCE_DIR}/linker/${map}.ld;${CMAKE_CURRENT_SOURCE_DIR}/linker/sections.ld")
  endforeach()
  # The F405 link is allowed to fail (an overflow is a finding, shown by scripts/firmware-check).
  set_target_properties(flatrate-fw-stm32f405.elf PROPERTIES EXCLUDE_FROM_ALL ON)
else()
  add_executable(flatrate-fw-host ${sources} host/platform_host.cpp host/sizes.cpp)
  fw_common(flatrate-fw-host)
  # Eigen has no SIMD for the M4 (scalar code); on x86 its SSE packets would sum products and
  # reductions in another order. The host build takes the scalar path too, so that both compute
  # the same operations in the same order.
  target_compile_definitions(flatrate-fw-host PRIVATE EIGEN_DONT_VECTORIZE)
  # The fixed-size sampler against the library's Trajectory::sample on the recorded plans.
  add_executable(flatrate-fw-sampler-check host/sampler_check.cpp)
  fw_common(flatrate-fw-sampler-check)
endif()
