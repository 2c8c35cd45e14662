# Runs flatrate-fly with ARGS (a ;-list) and checks its exit code (EXPECT_RC) and that its
# stdout+stderr match EXPECT_REGEX. Used by tests/flight/CMakeLists.txt for the CLI tests.
execute_process(COMMAND ${FLY} ${ARGS} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc STREQUAL EXPECT_RC)
  message(FATAL_ERROR "flatrate-fly ${ARGS}: exit code ${rc}, expected ${EXPECT_RC}\nstdout: ${out}\nstderr: ${err}")
endif()
if(NOT "${out}${err}" MATCHES "${EXPECT_REGEX}")
  message(FATAL_ERROR "flatrate-fly ${ARGS}: output does not match '${EXPECT_REGEX}'\nstdout: ${out}\nstderr: ${err}")
endif()
