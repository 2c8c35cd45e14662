# The LCM bridge (issue 10, docs/lcm.md): message validation, the transports, the two
# programs in lockstep and in real time, and the fault table. Every test is bounded in time;
# processes talk over udpm with ttl=0 (this machine only), each test on its own channel
# prefix so that parallel ctest runs do not hear each other.
flatrate_add_gtest(lcm_messages_test SOURCES lcm_messages_test.cpp LIBS flatrate::plant flatrate_lcm_messages)

set(_urdf ${PROJECT_SOURCE_DIR}/examples/models/firefly.urdf)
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
