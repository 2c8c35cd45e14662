# The C ABI compiled and called from plain C (no C++ in this test).
add_executable(c_api_test c_api_test.c)
find_package(Threads REQUIRED)
target_link_libraries(c_api_test PRIVATE flatrate::c m Threads::Threads)
target_compile_options(c_api_test PRIVATE -Wall -Wextra -Wpedantic -Werror)
set_target_properties(c_api_test PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_compile_definitions(c_api_test PRIVATE FLATRATE_EXPECTED_VERSION="${PROJECT_VERSION}"
  FLATRATE_MODELS_DIR="${PROJECT_SOURCE_DIR}/examples/models")
add_test(NAME c_api_from_c COMMAND c_api_test)
set_tests_properties(c_api_from_c PROPERTIES LABELS unit)

# Stale, forged and mistyped handles, struct sizes, oversized requests (issue 13).
add_executable(c_api_bad_input_test c_api_bad_input_test.c)
target_link_libraries(c_api_bad_input_test PRIVATE flatrate::c m)
target_compile_options(c_api_bad_input_test PRIVATE -Wall -Wextra -Wpedantic -Werror)
set_target_properties(c_api_bad_input_test PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
add_test(NAME c_api_bad_input COMMAND c_api_bad_input_test)
set_tests_properties(c_api_bad_input PROPERTIES LABELS unit)

# The struct-size and handle mechanisms of src/c_api_internal.hpp on this test's own types
# (src/c_api.cpp compiled in: the shared library hides these C++ symbols).
flatrate_add_gtest(c_api_internal_test SOURCES c_api_internal_test.cpp ${PROJECT_SOURCE_DIR}/src/c_api.cpp)
target_include_directories(c_api_internal_test PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(c_api_internal_test PRIVATE FLATRATE_VERSION_STRING="test")
target_link_libraries(c_api_internal_test PRIVATE Threads::Threads)

# The C controller and the Autopilot over one flight: bit-identical rotor commands (issue 23).
flatrate_add_gtest(c_api_chain_test SOURCES controller_chain_test.cpp LIBS flatrate::c)

# The Autopilot's floor and IMU clock through the C ABI, as plain C (issue 27, N9 and N10).
add_executable(c_api_autopilot_floor_test c_api_autopilot_floor_test.c)
target_link_libraries(c_api_autopilot_floor_test PRIVATE flatrate::c m)
target_compile_options(c_api_autopilot_floor_test PRIVATE -Wall -Wextra -Wpedantic -Werror)
set_target_properties(c_api_autopilot_floor_test PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
add_test(NAME c_api_autopilot_floor COMMAND c_api_autopilot_floor_test)
set_tests_properties(c_api_autopilot_floor PROPERTIES LABELS unit)

# Replanning in flight through the C ABI, as plain C (issue 25 part 5).
add_executable(c_api_replan_test c_api_replan_test.c)
target_link_libraries(c_api_replan_test PRIVATE flatrate::c m)
target_compile_options(c_api_replan_test PRIVATE -Wall -Wextra -Wpedantic -Werror)
set_target_properties(c_api_replan_test PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
add_test(NAME c_api_replan COMMAND c_api_replan_test)
set_tests_properties(c_api_replan PROPERTIES LABELS unit)

# the limits the vehicle has through the C ABI (issue 25 part 6), plain C
add_executable(c_api_vehicle_limits_test c_api_vehicle_limits_test.c)
target_link_libraries(c_api_vehicle_limits_test PRIVATE flatrate::c m)
target_compile_options(c_api_vehicle_limits_test PRIVATE -Wall -Wextra -Wpedantic -Werror)
set_target_properties(c_api_vehicle_limits_test PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
add_test(NAME c_api_vehicle_limits COMMAND c_api_vehicle_limits_test)
set_tests_properties(c_api_vehicle_limits PROPERTIES LABELS unit)
