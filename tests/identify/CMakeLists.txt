# Identification of k (issue 11 parts 3-5): the estimators on the Simbody plant's logs, against
# the plant's truth, and bad input for flatrate-identify.
if(TARGET flatrate::plant)
# Runs under the sanitizers too; it once failed there because libceres.a's Eigen instances
# mixed with ours (src/CMakeLists.txt says why the sanitizer build links libceres.so).
  flatrate_add_gtest(identify_test SOURCES identify_test.cpp LIBS flatrate::fit flatrate::plant)
endif()
if(TARGET flatrate-identify AND TARGET flatrate-fly)
  set(_dir ${CMAKE_CURRENT_BINARY_DIR}/cli)
  function(identify_cli_test name case rc regex)
    add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -DIDENTIFY=$<TARGET_FILE:flatrate-identify>
      -DFLY=$<TARGET_FILE:flatrate-fly> -DMODELS=${PROJECT_SOURCE_DIR}/examples/models -DDIR=${_dir}/${name}
      -DCASE=${case} -DEXPECT_RC=${rc} "-DEXPECT_REGEX=${regex}" -P ${CMAKE_CURRENT_SOURCE_DIR}/run_identify_cli.cmake)
    set_tests_properties(${name} PROPERTIES LABELS unit TIMEOUT 120)
  endfunction()
  identify_cli_test(identify_cli_flight identify 0 "\"ekf\": {\"k_wx\": [0-9.e-]+.*\"ml\": {\"k_T\": [0-9.e-]+.*\"batch\": {\"k\": \\[[0-9.e-]+, [0-9.e-]+, [0-9.e-]+, [0-9.e-]+\\], \"sigma\": \\[[0-9.e-]+.*\"truth\": \\[")
  identify_cli_test(identify_cli_missing missing 2 "flatrate-identify: cannot read sensor log '.*/nonexistent.csv'")
  identify_cli_test(identify_cli_empty empty 2 "flatrate-identify: sensor log '.*empty.csv' has no data rows")
  identify_cli_test(identify_cli_too_short short 2 "flatrate-identify: the log is too short: 20 samples")
  identify_cli_test(identify_cli_nan_rows nan 0 "skipped 3 rows holding NaN or inf \\(the first on line [0-9]+\\).*\"skipped_rows\": 3")
  identify_cli_test(identify_cli_garbage garbage 2 "flatrate-identify: .*garbage.csv:[0-9]+: 'abc' is not a number")
  identify_cli_test(identify_cli_rotor_mismatch rotors 2 "flatrate-identify: the log has 6 rotor columns, the URDF's vehicle 4 rotors")
  identify_cli_test(identify_cli_no_excitation hover 1 "not excited, no number given: k_wx .*k_wy .*k_wz .*\"k_wx\": null, \"k_wy\": null, \"k_wz\": null.*\"unobservable\": \\[\"k_wx\", \"k_wy\", \"k_wz\"\\]")
  # issue 27 N3-N5: what identification cannot know is refused, named, and not exit 0
  identify_cli_test(identify_cli_far_start farstart 2 "flatrate-identify: --initial-scale must be in \\[0.5, 2\\], got 1e-3")
  identify_cli_test(identify_cli_no_rotor_speeds norotors 1 "k_T \\(ML: the rotors do not turn.*\"ml\": {\"k_T\": null.*\"unobservable\": \\[.*\"k_T\"\\]")
  identify_cli_test(identify_cli_broken_accel accel 1 "not identified, no number given: k_T \\(ML: the accelerometer reads f_z up to 1e\\+200 m/s\\^2.*\"ml\": {\"k_T\": null.*\"unobservable\": \\[\"k_T\"\\]")
  identify_cli_test(identify_cli_wrong_urdf tilted 1 "k_wz \\(EKF: the estimate [0-9.e+-]+ is [0-9.e+-]+ x the URDF.s [0-9.e+-]+, beyond the factor 2.*\"k_wz\": null")
  identify_cli_test(identify_cli_fly_k flyk 0 "\"rms_position_error\": [0-9.e-]+")
  identify_cli_test(identify_cli_bad_k badk 2 "flatrate-fly: .*k.json: no number for k_wz")
endif()
