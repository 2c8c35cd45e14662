# Trajectory generation (issue 3): polynomial, KKT solve, time allocation, export.
flatrate_add_gtest(polynomial_test SOURCES polynomial_test.cpp)
flatrate_add_gtest(trajectory_solver_test SOURCES solver_test.cpp)
flatrate_add_gtest(trajectory_planner_test SOURCES planner_test.cpp)
flatrate_add_gtest(trajectory_test SOURCES trajectory_test.cpp)

# flatrate-plan end to end: a small CSV must plan (exit 0), bad input must exit 2.
if(TARGET flatrate-plan)
  add_test(NAME flatrate_plan_square
    COMMAND flatrate-plan ${CMAKE_CURRENT_SOURCE_DIR}/data/square.csv --vmax 2 --amax 2.5)
  add_test(NAME flatrate_plan_fixed_times
    COMMAND flatrate-plan ${CMAKE_CURRENT_SOURCE_DIR}/data/square.csv --order 7 --cost jerk --times 1,1,1,1)
  foreach(_case IN ITEMS "bad_nan.csv --vmax 2" "square.csv --order 8" "square.csv --vmax -1"
                        "single.csv --vmax 2" "dup.csv --vmax 2" "square.csv --times 1,0,1,1"
                        "square.csv --times 1e-3,1e3,1e-3,1e3" "square.csv --order 7 --times 1e-3,1e3,1e-3,1e3")
    string(MAKE_C_IDENTIFIER "${_case}" _id)
    add_test(NAME flatrate_plan_error_${_id}
      COMMAND ${CMAKE_COMMAND} -DPROG=$<TARGET_FILE:flatrate-plan>
        "-DARGS=${CMAKE_CURRENT_SOURCE_DIR}/data/${_case}" -DEXPECT=2
        -P ${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.cmake)
    set_tests_properties(flatrate_plan_error_${_id} PROPERTIES LABELS unit)
  endforeach()
  set_tests_properties(flatrate_plan_square flatrate_plan_fixed_times PROPERTIES
    LABELS unit PASS_REGULAR_EXPRESSION "\"segment_times\"")
endif()
