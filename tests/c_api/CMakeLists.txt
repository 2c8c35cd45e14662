# The C ABI compiled and called from plain C (no C++ in this test).
add_executable(c_api_test c_api_test.c)
target_link_libraries(c_api_test PRIVATE flatrate::c m)
target_compile_options(c_api_test PRIVATE -Wall -Wextra -Wpedantic -Werror)
set_target_properties(c_api_test PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_compile_definitions(c_api_test PRIVATE FLATRATE_EXPECTED_VERSION="${PROJECT_VERSION}"
  FLATRATE_MODELS_DIR="${PROJECT_SOURCE_DIR}/examples/models")
add_test(NAME c_api_from_c COMMAND c_api_test)
set_tests_properties(c_api_from_c PROPERTIES LABELS unit)
