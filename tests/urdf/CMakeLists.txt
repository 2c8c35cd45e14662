flatrate_add_gtest(urdf_test SOURCES urdf_test.cpp LIBS flatrate::urdf)
flatrate_add_gtest(waypoints_test SOURCES waypoints_test.cpp LIBS flatrate::urdf)

# flatrate-vehicle (issue 4): JSON values and exit codes, through run_vehicle.cmake.
# Expected FireFly values, by hand from examples/models/firefly.urdf (docs/allocation.md):
# l = 0.215 m, k_n = 8.54858e-6, k_m = 0.016, m = 1.53 kg, I = diag(0.0354903, 0.0466545,
# 0.0991051) about the CoM; k (eq 18) to 1e-4 relative. Against the paper's identified
# k = [5.5e-5, 4.5e-5, 2.5e-6, 6.7e-6] the RotorS model gives 0.94, 0.88, 0.55, 0.83 of
# it (a different vehicle setup, paper Sec. III-D): checked to lie within [0.5, 1.1] x paper.
if(TARGET flatrate-vehicle)
  set(_vehicle_script ${CMAKE_CURRENT_SOURCE_DIR}/run_vehicle.cmake)
  set(_firefly ${PROJECT_SOURCE_DIR}/examples/models/firefly.urdf)
  function(flatrate_vehicle_test name)
    cmake_parse_arguments(ARG "" "RC;OUT;ERR;JSON" "ARGS" ${ARGN})
    string(REPLACE ";" "^^" args "${ARG_ARGS}")  # one -D argument; split again in the script
    set(defs -DEXE=$<TARGET_FILE:flatrate-vehicle> "-DARGS=${args}" -DEXPECT_RC=${ARG_RC})
    if(DEFINED ARG_OUT)
      list(APPEND defs "-DEXPECT_OUT=${ARG_OUT}")
    endif()
    if(DEFINED ARG_ERR)
      list(APPEND defs "-DEXPECT_ERR=${ARG_ERR}")
    endif()
    if(DEFINED ARG_JSON)
      list(APPEND defs "-DJSON_CHECKS=${ARG_JSON}")
    endif()
    add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} ${defs} -P ${_vehicle_script})
    set_tests_properties(${name} PROPERTIES LABELS integration)
  endfunction()

  flatrate_vehicle_test(vehicle_firefly_json ARGS ${_firefly} RC 0 JSON
    "mass:1.5299:1.5301|rotors:#6|rank:4:4|k:#4|allocation_matrix:#4|allocation_matrix,0:#6|hover_speeds:#6\
|k,0:5.1782e-05:5.1792e-05|k,1:3.9393e-05:3.9401e-05|k,2:1.37989e-06:1.38016e-06|k,3:5.5868e-06:5.5878e-06\
|k,0:2.75e-05:6.05e-05|k,1:2.25e-05:4.95e-05|k,2:1.25e-06:2.75e-06|k,3:3.35e-06:7.37e-06\
|allocation_matrix,0,0:0.4999999:0.5000001|allocation_matrix,0,1:0.9999999:1.0000001|allocation_matrix,0,4:-1.0000001:-0.9999999\
|allocation_matrix,1,0:-0.8660255:-0.8660253|allocation_matrix,1,1:-1e-9:1e-9|allocation_matrix,1,2:0.8660253:0.8660255\
|allocation_matrix,2,0:-1.0000001:-0.9999999|allocation_matrix,2,1:0.9999999:1.0000001|allocation_matrix,3,5:0.9999999:1.0000001\
|hover_speeds,0:540.9:541.0|hover_speeds,5:540.9:541.0|rotors,0,spin:1:1|rotors,1,spin:-1:-1\
|rotors,0,n_max:838:838|rotors,0,k_n:8.548e-06:8.549e-06|rotors,0,k_m:0.016:0.016\
|rotors,0,position,0:0.18619:0.18620|rotors,0,position,1:0.10749:0.10751|inertia,0,1:-1e-12:1e-12")
  # rotors 1 and 4 (an opposite pair): yaw is lost, four rotors carry the hover
  flatrate_vehicle_test(vehicle_firefly_fail_pair ARGS ${_firefly} --fail 1,4 RC 0 JSON
    "failure,failed:#2|failure,dropped_axes:#1|failure,dropped_axes,0:=yaw|failure,status:=limited\
|failure,hover_speeds,0:0:0|failure,hover_speeds,3:0:0|failure,hover_speeds,1:662.4:662.6|failure,hover_speeds,5:662.4:662.6\
|failure,achieved,3:9.8099999:9.8100001|failure,achieved,0:-1e-9:1e-9|failure,achieved,1:-1e-9:1e-9")
  # rotors 1 and 2: 7.85 of 9.81 m/s^2 of thrust with zero moments, and rotors 1-3: no zero
  # roll/pitch moment at hover at all. Neither can hover: infeasible, exit 1 (issue 27, N2),
  # the JSON printed all the same with the best the rotors left can do
  flatrate_vehicle_test(vehicle_firefly_fail_two_adjacent ARGS ${_firefly} --fail 1,2 RC 1 JSON
    "failure,status:=infeasible|failure,achieved,3:7.84:7.86|failure,achieved,0:-1e-9:1e-9|failure,achieved,1:-1e-9:1e-9")
  flatrate_vehicle_test(vehicle_firefly_fail_three ARGS ${_firefly} --fail 1,2,3 RC 1 JSON "failure,status:=infeasible")
  # one rotor: all four axes kept, hover exact within the limits (opposite rotor stopped)
  # rotor 2 failed: a PNPNPN hexacopter cannot hold zero yaw moment at hover with a margin, so
  # the allocator gives yaw up (issue 9) and every live rotor hovers well inside its range
  flatrate_vehicle_test(vehicle_firefly_fail_one ARGS ${_firefly} --fail=2 RC 0 JSON
    "failure,dropped_axes:#1|failure,dropped_axes,0:=yaw|failure,status:=limited|failure,hover_speeds,1:0:0\
|failure,achieved,3:9.8099999:9.8100001|failure,achieved,0:-1e-9:1e-9|failure,achieved,1:-1e-9:1e-9\
|failure,hover_speeds,0:100:838|failure,hover_speeds,2:100:838|failure,hover_speeds,3:100:838|failure,hover_speeds,4:100:838|failure,hover_speeds,5:100:838")
  # the tilted hexacopter minus rotor 1 can hover with zero yaw moment (rotor margin 0.042 >
  # min_hover_margin 0.02): yaw is kept, so it does not spin up (issue 13 part 2). Its
  # pseudo-inverse hover runs rotor 4 slow (49.7 rad/s), inside the range.
  flatrate_vehicle_test(vehicle_hexacopter_tilted_fail_one ARGS ${PROJECT_SOURCE_DIR}/examples/models/hexacopter_tilted.urdf
    --fail 1 RC 0 JSON "failure,dropped_axes:#0|failure,achieved,2:-1e-9:1e-9|failure,achieved,3:9.8099999:9.8100001\
|failure,hover_speeds,0:0:0|failure,hover_speeds,1:100:838|failure,hover_speeds,3:1:838|failure,hover_speeds,5:100:838")
  # every shipped model loads and has full rank
  foreach(model quadrotor_x quadrotor_plus hexacopter_tilted)
    flatrate_vehicle_test(vehicle_${model}_json ARGS ${PROJECT_SOURCE_DIR}/examples/models/${model}.urdf RC 0
      JSON "rank:4:4|hover_speeds,0:1:100000|k,3:1e-9:1")
  endforeach()
  # every rotor failed (issue 13, finding 13): the JSON says infeasible and the exit code is 1
  flatrate_vehicle_test(vehicle_firefly_fail_all ARGS ${_firefly} --fail 1,2,3,4,5,6 RC 1 JSON
    "failure,status:=infeasible|failure,failed:#6|failure,dropped_axes:#4|failure,hover_speeds,0:0:0")
  # errors: exit code 2, one line on stderr, nothing on stdout
  flatrate_vehicle_test(vehicle_missing_file ARGS ${CMAKE_CURRENT_BINARY_DIR}/no_such.urdf RC 2 ERR "^flatrate-vehicle: .*no_such")
  flatrate_vehicle_test(vehicle_no_file RC 2 ERR "^flatrate-vehicle: no URDF file")
  flatrate_vehicle_test(vehicle_fail_out_of_range ARGS ${_firefly} --fail 7 RC 2 ERR "rotor 7 does not exist")
  flatrate_vehicle_test(vehicle_fail_zero ARGS ${_firefly} --fail 0 RC 2 ERR "rotor 0 does not exist")
  flatrate_vehicle_test(vehicle_fail_not_a_number ARGS ${_firefly} --fail 1,x RC 2 ERR "'x' is not a rotor number")
  flatrate_vehicle_test(vehicle_fail_empty_item ARGS ${_firefly} --fail 1,,2 RC 2 ERR "is not a rotor number")
  flatrate_vehicle_test(vehicle_fail_missing_list ARGS ${_firefly} --fail RC 2 ERR "option --fail needs a value")
  flatrate_vehicle_test(vehicle_unknown_option ARGS ${_firefly} --bogus RC 2 ERR "unknown option")
  # issue 27 N14: a vehicle no rigid body can be (validate(), rotor_geometry.hpp)
  flatrate_impossible_urdfs(${CMAKE_CURRENT_BINARY_DIR})
  flatrate_vehicle_test(vehicle_impossible_inertia ARGS ${CMAKE_CURRENT_BINARY_DIR}/firefly_impossible_inertia.urdf
    RC 2 ERR "^flatrate-vehicle: .*firefly_impossible_inertia.urdf: vehicle inertia is not a rigid body's: the largest principal moment exceeds the sum of the other two by over 25 %")
  flatrate_vehicle_test(vehicle_tiny_mass ARGS ${CMAKE_CURRENT_BINARY_DIR}/firefly_tiny_mass.urdf
    RC 2 ERR "^flatrate-vehicle: .*firefly_tiny_mass.urdf: vehicle mass 7e-300 kg is outside \\[0.001, 10000\\] kg")
endif()
