# Control tests (issue 4): outer loop, gain design, rate loop, baselines, and the
# guarantees of the control path (no heap, one transcendental call, no NaN).
flatrate_add_gtest(control_test SOURCES
  position_controller_test.cpp
  heading_test.cpp
  gain_design_test.cpp
  rate_controller_test.cpp
  baselines_test.cpp
  closed_loop_test.cpp
  rotor_drag_test.cpp
  math_atan2_test.cpp)

# The guarantees: global operator new/delete replaced and malloc/calloc/realloc/free and
# the libm transcendental functions wrapped at link time, all counting.
flatrate_add_gtest(control_guarantees_test SOURCES guarantees_test.cpp)
target_compile_definitions(control_guarantees_test PRIVATE FLATRATE_COUNTING_BUILD=1)
target_link_options(control_guarantees_test PRIVATE
  "LINKER:--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free,--wrap=aligned_alloc,--wrap=posix_memalign"
  "LINKER:--wrap=atan2,--wrap=atan2f,--wrap=atan,--wrap=atanf,--wrap=sin,--wrap=sinf,--wrap=cos,--wrap=cosf"
  "LINKER:--wrap=sincos,--wrap=sincosf,--wrap=tan,--wrap=tanf,--wrap=asin,--wrap=asinf,--wrap=acos,--wrap=acosf"
  "LINKER:--wrap=exp,--wrap=expf,--wrap=log,--wrap=logf,--wrap=pow,--wrap=powf,--wrap=fmod,--wrap=fmodf")

# The control and allocation headers compile with -fno-exceptions -fno-rtti under C++17
# and C++20 (a plain program that also runs every component once, float and double).
# (Not in the sanitizer build: a compile check, the other tests run the same components.)
foreach(std 17 20)
  if(FLATRATE_SANITIZE)
    break()
  endif()
  add_executable(control_headers_cxx${std} headers_compile_check.cpp)
  target_link_libraries(control_headers_cxx${std} PRIVATE flatrate::flatrate)
  set_target_properties(control_headers_cxx${std} PROPERTIES CXX_STANDARD ${std} CXX_STANDARD_REQUIRED ON)
  target_compile_options(control_headers_cxx${std} PRIVATE -fno-exceptions -fno-rtti)
  flatrate_warnings(control_headers_cxx${std})
  add_test(NAME control_headers_cxx${std} COMMAND control_headers_cxx${std})
  set_tests_properties(control_headers_cxx${std} PROPERTIES LABELS unit)
endforeach()
