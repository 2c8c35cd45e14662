# Closed-loop flight tests (issue 6): the runner flies the paper's experiments on the Simbody
# plant. flight.hpp includes no Simbody header, so no SIMBODY flag is needed.
flatrate_add_gtest(flight_test SOURCES flight_test.cpp text_buffer_test.cpp LIBS flatrate::plant)

# The command line: a short flight prints the issue's JSON keys; bad input exits 2 with one
# clear line on stderr, never a crash.
if(TARGET flatrate-fly)
  set(_urdf ${PROJECT_SOURCE_DIR}/examples/models/firefly.urdf)
  function(flight_cli_test name rc regex)
    add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -DFLY=$<TARGET_FILE:flatrate-fly>
      "-DARGS=${ARGN}" -DEXPECT_RC=${rc} "-DEXPECT_REGEX=${regex}"
      -P ${CMAKE_CURRENT_SOURCE_DIR}/run_fly_cli.cmake)
    set_tests_properties(${name} PROPERTIES LABELS unit TIMEOUT 60)
  endfunction()
  flight_cli_test(flight_cli_hover 0
    "\"rms_position_error\": [0-9.e-]+, \"max_position_error\".*\"rms_position_error_xyz\": \\[.*\"crashed\": false"
    --urdf ${_urdf} --scenario hover --duration 2 --seed 3)
  flight_cli_test(flight_cli_rotor_failure 0 "\"altitude_loss\".*\"lateral_deviation\".*\"recovery_time\""
    --urdf ${_urdf} --scenario rotor-failure --duration 3)
  flight_cli_test(flight_cli_missing_urdf 2 "flatrate-fly: .*/nonexistent/x.urdf"
    --urdf /nonexistent/x.urdf --scenario hover)
  flight_cli_test(flight_cli_unknown_scenario 2 "flatrate-fly: unknown scenario 'barrel-roll'"
    --urdf ${_urdf} --scenario barrel-roll)
  flight_cli_test(flight_cli_unknown_controller 2 "flatrate-fly: unknown controller 'pid'"
    --urdf ${_urdf} --scenario hover --controller pid)
  flight_cli_test(flight_cli_bad_duration 2 "flatrate-fly: --duration must be in \\[0.01, 3600\\] s, got -3"
    --urdf ${_urdf} --scenario hover --duration -3)
  flight_cli_test(flight_cli_no_urdf 2 "flatrate-fly: --urdf is required" --scenario hover)
  # The integrator (issue 27 part 7): any by name, case-insensitive; error control only for
  # Simbody's; an unknown name exits 2.
  flight_cli_test(flight_cli_integrator_heun 0 "\"rms_position_error\": [0-9.e-]+.*\"crashed\": false"
    --urdf ${_urdf} --scenario hover --duration 1 --settle 0.5 --integrator heun)
  flight_cli_test(flight_cli_integrator_error_controlled 0 "\"rms_position_error\": [0-9.e-]+.*\"crashed\": false"
    --urdf ${_urdf} --scenario hover --duration 1 --settle 0.5 --integrator RungeKuttaMerson --accuracy 1e-8)
  flight_cli_test(flight_cli_integrator_unknown 2 "flatrate-fly: unknown integrator 'Euler4'"
    --urdf ${_urdf} --scenario hover --integrator Euler4)
  flight_cli_test(flight_cli_integrator_fixed_step_only 2
    "flatrate-fly: world: AdamsBashforth2 steps at the fixed tick; an accuracy \\(error control\\) is for Simbody's integrators"
    --urdf ${_urdf} --scenario hover --accuracy 1e-8)
  # issue 27 N14: a vehicle no rigid body can be is refused before anything flies (1e-300 kg
  # once crashed at t = 0)
  flatrate_impossible_urdfs(${CMAKE_CURRENT_BINARY_DIR})
  flight_cli_test(flight_cli_impossible_inertia 2 "flatrate-fly: .*firefly_impossible_inertia.urdf: vehicle inertia is not a rigid body's"
    --urdf ${CMAKE_CURRENT_BINARY_DIR}/firefly_impossible_inertia.urdf --scenario hover --duration 1)
  flight_cli_test(flight_cli_tiny_mass 2 "flatrate-fly: .*firefly_tiny_mass.urdf: vehicle mass 7e-300 kg is outside \\[0.001, 10000\\] kg"
    --urdf ${CMAKE_CURRENT_BINARY_DIR}/firefly_tiny_mass.urdf --scenario hover --duration 1)
  # The position floor (issue 13 part 2): a plan that dips below it is refused before flight.
  set(_dip ${PROJECT_SOURCE_DIR}/tests/trajectory/data/dip.csv)
  flight_cli_test(flight_cli_floor_refused 2
    "flatrate-fly: trajectory: the reference leaves the position box: z = -?[0-9.]+ m at t = [0-9.]+ s, below the floor 0.5 m"
    --urdf ${_urdf} --waypoints ${_dip} --floor 0.5 --floor-margin 0)
  # The floor margin (issue 27 part 2): by default the reference keeps 0.3 m above the floor; the
  # diagonal at 1 m flies above a floor at 0.6 m, not above one at 0.8 m, and says why.
  flight_cli_test(flight_cli_floor_margin_refused 2
    "flatrate-fly: trajectory: waypoint 0 has z = 1 m, outside the position box \\[1.1, inf\\] \\(the floor 0.8 m plus the margin 0.3 m: --floor-margin\\)"
    --urdf ${_urdf} --scenario diagonal --floor 0.8 --duration 1)
  flight_cli_test(flight_cli_floor_margin_kept 0 "\"crashed\": false"
    --urdf ${_urdf} --scenario diagonal --floor 0.6 --duration 1 --settle 0.5)
  flight_cli_test(flight_cli_floor_margin_bad 2 "flatrate-fly: --floor-margin must be in \\[0, 10\\] m, got -1"
    --urdf ${_urdf} --scenario hover --floor-margin -1)
  flight_cli_test(flight_cli_floor_bad 2 "flatrate-fly: --floor: a height in m or none, got 'nan'" --urdf ${_urdf} --scenario hover --floor nan)
  # Model error (issue 11 part 1): out of [-0.5, 0.5] exits 2 naming the quantity; a short
  # flight with one reports it.
  flight_cli_test(flight_cli_model_error_range 2 "flatrate-fly: model error: kn = -0.6 is outside \\[-0.5, 0.5\\]"
    --urdf ${_urdf} --scenario hover --model-error mass=0.1,kn=-0.6)
  flight_cli_test(flight_cli_model_error_bad_random 2 "flatrate-fly: model error: random:0.9 is outside \\[0, 0.5\\]"
    --urdf ${_urdf} --scenario hover --model-error random:0.9)
  flight_cli_test(flight_cli_model_error 0 "\"model_error\": {\"mass\": 0.2, .*\"k_n\": -0.15"
    --urdf ${_urdf} --scenario hover --duration 1 --noise none --model-error mass=0.2,kn=-0.15)
endif()
