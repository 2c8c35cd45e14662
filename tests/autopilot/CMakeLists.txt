# Autopilot tests (issue 9): modes, events, bad input, rotor failure, float and double, and the
# no-heap guarantee of the on_* calls and tick() (counting, as the control guarantees do).
flatrate_add_gtest(autopilot_test SOURCES autopilot_test.cpp outer_loop_test.cpp control_chain_test.cpp)

flatrate_add_gtest(autopilot_no_heap_test SOURCES autopilot_no_heap_test.cpp NOT_SANITIZED)
if(TARGET autopilot_no_heap_test)
  target_link_options(autopilot_no_heap_test PRIVATE
    "LINKER:--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free,--wrap=aligned_alloc,--wrap=posix_memalign")
endif()

# The inversion controller alone (FLATRATE_BASELINES=0, as the firmware builds it): its own
# executable without the library's explicit instances, which carry the baselines.
add_executable(inversion_only_test inversion_only_test.cpp)
target_link_libraries(inversion_only_test PRIVATE flatrate::flatrate GTest::gtest GTest::gtest_main)
target_compile_definitions(inversion_only_test PRIVATE FLATRATE_BASELINES=0)
flatrate_warnings(inversion_only_test)
gtest_discover_tests(inversion_only_test DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
