# The LCM bridge (issue 10, docs/lcm.md): message validation, the transports, the two
# programs in lockstep and in real time, and the fault table. Every test is bounded in time;
# processes talk over udpm with ttl=0 (this machine only), each test on its own channel
# prefix so that parallel ctest runs do not hear each other.
flatrate_add_gtest(lcm_messages_test SOURCES lcm_messages_test.cpp LIBS flatrate::plant flatrate_lcm_messages)

set(_urdf ${PROJECT_SOURCE_DIR}/examples/models/firefly.urdf)
# These run under the sanitizers too. They once aborted there: GCC 12's vptr check miscompiles
# LCM's member-function subscribe, so the bridge subscribes plain functions
# (plant/src/lcm_transport.cpp, docs/lcm.md).
# flatrate-fly --transport lcm (memq://, one process) flies the same flight as the direct
# transport: the truth traces are equal byte for byte (hex floats), and so are the metrics.
if(TARGET flatrate-fly)
  foreach(_scenario hover diagonal)
    add_test(NAME lcm_fly_memq_equals_direct_${_scenario}
      COMMAND ${CMAKE_COMMAND} -DFLY=$<TARGET_FILE:flatrate-fly> -DURDF=${_urdf} -DSCENARIO=${_scenario}
        -DWORK=${CMAKE_CURRENT_BINARY_DIR}/memq_${_scenario} -P ${CMAKE_CURRENT_SOURCE_DIR}/fly_memq_equals_direct.cmake)
    set_tests_properties(lcm_fly_memq_equals_direct_${_scenario} PROPERTIES LABELS integration TIMEOUT 60)
  endforeach()
endif()

# The two programs as processes: lockstep equals in-process, and the fault table.
if(TARGET flatrate-sim AND TARGET flatrate-autopilot)
  find_package(Threads REQUIRED)
  add_executable(bridge_process_test bridge_process_test.cpp)
  target_link_libraries(bridge_process_test PRIVATE flatrate::plant flatrate_lcm_messages GTest::gtest GTest::gtest_main Threads::Threads)
  target_compile_definitions(bridge_process_test PRIVATE
    FLATRATE_MODELS_DIR="${PROJECT_SOURCE_DIR}/examples/models"
    FLATRATE_SIM="$<TARGET_FILE:flatrate-sim>" FLATRATE_AUTOPILOT="$<TARGET_FILE:flatrate-autopilot>"
    FLATRATE_LCM_TEST_DIR="${CMAKE_CURRENT_BINARY_DIR}")
  add_dependencies(bridge_process_test flatrate-sim flatrate-autopilot)
  flatrate_warnings(bridge_process_test)
  flatrate_use_instances(bridge_process_test)
  gtest_discover_tests(bridge_process_test DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS integration TIMEOUT 60)
endif()

# Bad command lines of the two programs: exit 2 with one clear line, never a hang or a crash.
if(TARGET flatrate-sim AND TARGET flatrate-autopilot)
  function(bridge_cli_test name program rc regex)
    add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -DFLY=$<TARGET_FILE:${program}>
      "-DARGS=${ARGN}" -DEXPECT_RC=${rc} "-DEXPECT_REGEX=${regex}"
      -P ${PROJECT_SOURCE_DIR}/tests/flight/run_fly_cli.cmake)
    set_tests_properties(${name} PROPERTIES LABELS unit TIMEOUT 30)
  endfunction()
  bridge_cli_test(lcm_cli_sim_no_urdf flatrate-sim 2 "flatrate-sim: --urdf is required" --scenario hover)
  bridge_cli_test(lcm_cli_sim_bad_hold flatrate-sim 2 "flatrate-sim: --hold must be in \\(0, 3600\\] s, got -1" --urdf ${_urdf} --hold -1)
  bridge_cli_test(lcm_cli_sim_bad_url flatrate-sim 2 "flatrate-sim: lcm: cannot open 'bogus://x'"
    --urdf ${_urdf} --scenario hover --url bogus://x)
  bridge_cli_test(lcm_cli_sim_no_autopilot flatrate-sim 3 "flatrate-sim: lockstep: no command answering t = 0.001"
    --urdf ${_urdf} --scenario hover --url udpm://239.255.76.67:7717?ttl=0 --prefix NOBODY_ --wait 0.3)
  # LCM reads a channel name as a regular expression: '.' in a prefix would hear other prefixes.
  bridge_cli_test(lcm_cli_sim_bad_prefix flatrate-sim 2
    "flatrate-sim: transport: prefix 'uav[.]1_' has a character other than letters, digits"
    --urdf ${_urdf} --scenario hover --url memq:// --prefix uav.1_)
  bridge_cli_test(lcm_cli_autopilot_long_prefix flatrate-autopilot 2
    "flatrate-autopilot: transport: prefix 'PPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPP' longer than 41 characters"
    --urdf ${_urdf} --scenario hover --url memq:// --prefix PPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPPP)
  bridge_cli_test(lcm_cli_autopilot_unknown_option flatrate-autopilot 2 "flatrate-autopilot: unknown option --bogus"
    --urdf ${_urdf} --bogus 1)
  bridge_cli_test(lcm_cli_autopilot_unknown_scenario flatrate-autopilot 2
    "flatrate-autopilot: unknown scenario 'barrel-roll'" --urdf ${_urdf} --scenario barrel-roll)
  bridge_cli_test(lcm_cli_fly_unknown_transport flatrate-fly 2 "flatrate-fly: unknown transport 'carrier-pigeon'"
    --urdf ${_urdf} --scenario hover --transport carrier-pigeon)
endif()
