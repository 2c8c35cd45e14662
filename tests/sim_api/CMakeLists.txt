# The Autopilot's C ABI (libflatrate_c) and the simulation C ABI (libflatrate_sim), called from
# plain C: the onboard stack flying the Simbody plant through C only (issue 9).
add_executable(sim_api_test sim_api_test.c)
target_link_libraries(sim_api_test PRIVATE flatrate::c flatrate::sim m)
target_compile_options(sim_api_test PRIVATE -Wall -Wextra -Wpedantic -Werror)
set_target_properties(sim_api_test PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_compile_definitions(sim_api_test PRIVATE FLATRATE_MODELS_DIR="${PROJECT_SOURCE_DIR}/examples/models")
add_test(NAME sim_api_from_c COMMAND sim_api_test)
set_tests_properties(sim_api_from_c PROPERTIES LABELS integration TIMEOUT 300)

# NaN/Inf injection into the Autopilot's events while it flies the plant (issue 13 part 4):
# 20000 here; the 1e6 run is `autopilot_injection 1000000` (bench/README.md).
add_executable(autopilot_injection autopilot_injection.c)
target_link_libraries(autopilot_injection PRIVATE flatrate::c flatrate::sim m)
target_compile_options(autopilot_injection PRIVATE -Wall -Wextra -Wpedantic -Werror)
set_target_properties(autopilot_injection PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
target_compile_definitions(autopilot_injection PRIVATE FLATRATE_MODELS_DIR="${PROJECT_SOURCE_DIR}/examples/models")
add_test(NAME autopilot_nan_injection COMMAND autopilot_injection 20000 1)
set_tests_properties(autopilot_nan_injection PROPERTIES LABELS integration TIMEOUT 300
  PASS_REGULAR_EXPRESSION ": 0 non-finite commands, 0 out of \\[0, n_max\\], 0 corrupt events accepted")
