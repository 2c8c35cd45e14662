# Trajectory generation (issue 3): polynomial, KKT solve, time allocation, export.
flatrate_add_gtest(polynomial_test SOURCES polynomial_test.cpp)
flatrate_add_gtest(trajectory_solver_test SOURCES solver_test.cpp NOT_SANITIZED)
flatrate_add_gtest(trajectory_planner_test SOURCES planner_test.cpp NOT_SANITIZED)
flatrate_add_gtest(trajectory_test SOURCES trajectory_test.cpp circle_test.cpp)
flatrate_add_gtest(trajectory_position_box_test SOURCES position_box_test.cpp)
flatrate_add_gtest(trajectory_double_double_test SOURCES double_double_test.cpp)
flatrate_add_gtest(trajectory_replan_test SOURCES replan_test.cpp NOT_SANITIZED)
flatrate_add_gtest(trajectory_vehicle_limits_test SOURCES vehicle_limits_test.cpp NOT_SANITIZED)
# The workspace (issue 25, part 3): no heap call after the first solve of a size, counted by
# replacing operator new and wrapping malloc and its relatives (tests/control/heap_counting.hpp).
flatrate_add_gtest(trajectory_workspace_test SOURCES solver_workspace_test.cpp NOT_SANITIZED)
if(TARGET trajectory_workspace_test)
  target_link_options(trajectory_workspace_test PRIVATE
    "LINKER:--wrap=malloc,--wrap=calloc,--wrap=realloc,--wrap=free,--wrap=aligned_alloc,--wrap=posix_memalign")
endif()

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
  # replanning from a state (issue 25 part 5): in motion it plans; beyond the limit it is refused
  add_test(NAME flatrate_plan_start_state
    COMMAND flatrate-plan ${CMAKE_CURRENT_SOURCE_DIR}/data/square.csv --vmax 2 --amax 2.5 --start-velocity 1,0.5,0
            --start-acceleration 0.5,0,0)
  add_test(NAME flatrate_plan_error_start_beyond_the_limit
    COMMAND ${CMAKE_COMMAND} -DPROG=$<TARGET_FILE:flatrate-plan>
      "-DARGS=${CMAKE_CURRENT_SOURCE_DIR}/data/square.csv --vmax 2 --start-velocity 3,0,0" -DEXPECT=2
      -P ${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.cmake)
  add_test(NAME flatrate_plan_error_start_yaw_without_a_yaw_column
    COMMAND ${CMAKE_COMMAND} -DPROG=$<TARGET_FILE:flatrate-plan>
      "-DARGS=${CMAKE_CURRENT_SOURCE_DIR}/data/square.csv --vmax 2 --start-velocity 1,0,0,0.5" -DEXPECT=2
      -P ${CMAKE_CURRENT_SOURCE_DIR}/expect_exit.cmake)
  set_tests_properties(flatrate_plan_error_start_beyond_the_limit flatrate_plan_error_start_yaw_without_a_yaw_column
    PROPERTIES LABELS unit)
  set_tests_properties(flatrate_plan_square flatrate_plan_fixed_times flatrate_plan_start_state PROPERTIES
    LABELS unit PASS_REGULAR_EXPRESSION "\"segment_times\"")
endif()

# flatrate-plan bad input (issue 13, findings 1-5): plan_cli_check.cmake.
if(TARGET flatrate-plan)
  function(flatrate_plan_cli_test name)
    cmake_parse_arguments(ARG "" "RC;ERR;SEGMENTS;INPUT;STDOUT_FILE;ULIMIT_F" "ARGS" ${ARGN})
    string(REPLACE ";" "^^" args "${ARG_ARGS}")
    set(defs -DPROG=$<TARGET_FILE:flatrate-plan> "-DARGS=${args}" -DEXPECT_RC=${ARG_RC}
      -DWORK=${CMAKE_CURRENT_BINARY_DIR}/plan_cli)
    foreach(k ERR SEGMENTS INPUT STDOUT_FILE ULIMIT_F)
      if(DEFINED ARG_${k})
        list(APPEND defs "-D${k}=${ARG_${k}}")
      endif()
    endforeach()
    list(TRANSFORM defs REPLACE "^-DERR=" "-DEXPECT_ERR=")
    add_test(NAME plan_cli_${name} COMMAND ${CMAKE_COMMAND} ${defs} -P ${CMAKE_CURRENT_SOURCE_DIR}/plan_cli_check.cmake)
    set_tests_properties(plan_cli_${name} PROPERTIES LABELS unit TIMEOUT 150)
  endfunction()
  set(_square ${CMAKE_CURRENT_SOURCE_DIR}/data/square.csv)
  flatrate_plan_cli_test(long_comment_line INPUT long_comment ARGS --vmax 2 RC 0 SEGMENTS 2)        # 1
  flatrate_plan_cli_test(long_data_line INPUT long_line ARGS --vmax 2 RC 0 SEGMENTS 2)              # 1
  flatrate_plan_cli_test(crlf INPUT crlf ARGS --vmax 2 RC 0 SEGMENTS 2)
  flatrate_plan_cli_test(sample_tiny_dt ARGS ${_square} --vmax 2 --sample 1e-9 ${CMAKE_CURRENT_BINARY_DIR}/plan_cli/tiny.csv
    RC 2 ERR "--sample 1e-09 .* more than the 1000000 allowed")                                        # 2
  flatrate_plan_cli_test(sample_full_disk ARGS ${_square} --vmax 2 --sample 0.01 /dev/full
    RC 2 ERR "cannot write /dev/full")                                                                 # 3
  flatrate_plan_cli_test(sample_file_size_limit ULIMIT_F 4 ARGS ${_square} --vmax 2 --sample 0.001
    ${CMAKE_CURRENT_BINARY_DIR}/plan_cli/limited.csv RC 2 ERR "cannot write .*limited.csv")             # 3
  flatrate_plan_cli_test(json_full_disk STDOUT_FILE /dev/full ARGS ${_square} --vmax 2
    RC 2 ERR "cannot write the JSON")                                                                  # 3
  flatrate_plan_cli_test(vmax_huge ARGS ${_square} --vmax 1e300 RC 2 ERR "not finite")                 # 4
  flatrate_plan_cli_test(order_wraps ARGS ${_square} --vmax 2 --order 4294967307 RC 2 ERR "--order must be 7, 9 or 11")  # 5
  flatrate_plan_cli_test(continuity_wraps ARGS ${_square} --vmax 2 --continuity 4294967300 RC 2
    ERR "--continuity must be an integer in 0..11")                                                               # 5
  set(_dip ${CMAKE_CURRENT_SOURCE_DIR}/data/dip.csv)
  flatrate_plan_cli_test(floor_refused ARGS ${_dip} --vmax 2 --amax 2.5 --floor 0.5 RC 2
    ERR "infeasible: the reference leaves the position box: z = -?[0-9.e-]+ m at t = [0-9.]+ s, below the floor 0.5 m")
  flatrate_plan_cli_test(floor_fixed_times ARGS ${_dip} --times 1,2 --floor 0.5 RC 2 ERR "below the floor 0.5 m")
  flatrate_plan_cli_test(floor_met ARGS ${_dip} --vmax 2 --amax 2.5 --floor -0.2 RC 0 SEGMENTS 2)  # z min -0.165
  flatrate_plan_cli_test(box_bad ARGS ${_dip} --vmax 2 --box 0,0,0,1,1 RC 2 ERR "--box needs 6 numbers")
  flatrate_plan_cli_test(box_inverted ARGS ${_dip} --vmax 2 --box 5,-1,0,-1,1,3 RC 2 ERR "axis x needs lower <= upper")
  flatrate_plan_cli_test(rest_wraps ARGS ${_square} --vmax 2 --rest 4294967297 RC 2 ERR "--rest must be an integer in 0..11")    # 5
  # the limits the vehicle has (issue 25 part 6): from a URDF, given directly, and refused
  set(_firefly ${PROJECT_SOURCE_DIR}/examples/models/firefly.urdf)
  flatrate_plan_cli_test(vehicle_firefly ARGS ${_square} --vehicle ${_firefly} RC 0 SEGMENTS 4)
  flatrate_plan_cli_test(vehicle_limits_given ARGS ${_square} --vmax 2 --thrust-max 11 --body-rate 0.5 RC 0 SEGMENTS 4)
  flatrate_plan_cli_test(vehicle_missing ARGS ${_square} --vehicle /nonexistent.urdf RC 2 ERR "--vehicle /nonexistent.urdf")
  flatrate_plan_cli_test(vehicle_thrust_below_g ARGS ${_square} --thrust-max 9 RC 2 ERR "infeasible: thrust limit 9 m/s.2")
  flatrate_plan_cli_test(vehicle_margin_too_big ARGS ${_square} --vehicle ${_firefly} --thrust-margin 0.9 RC 2
    ERR "--vehicle .*firefly.urdf: vehicle limits: the thrust range .* does not contain g")
  flatrate_plan_cli_test(vehicle_negative ARGS ${_square} --vmax 2 --body-rate -1 RC 2 ERR "--body-rate must be in")
  flatrate_plan_cli_test(vehicle_fixed_times ARGS ${_square} --times 1,1,1,1 --thrust-max 12 RC 2
    ERR "need the time allocation")
endif()
