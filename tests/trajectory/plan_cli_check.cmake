# flatrate-plan bad-input checks (issue 13, part 1): run PROG and check its exit code, its
# one-line stderr and its JSON.
#   -DPROG=<flatrate-plan> -DARGS=<arguments separated by ^^> -DEXPECT_RC=<int>
#   [-DEXPECT_ERR=<regex>]     stderr must match and be one line; stdout must then be empty
#   [-DSEGMENTS=<n>]           the JSON's segment_times must have n entries
#   [-DINPUT=<kind>]           write the waypoint file WORK/<kind>.csv first and pass it as
#                              the first argument; kinds: long_comment, long_line, crlf
#   [-DSTDOUT_FILE=<path>]     send stdout there (e.g. /dev/full)
#   [-DULIMIT_F=<blocks>]      run under `ulimit -f` (a file-size limit), through /bin/sh
#   -DWORK=<scratch dir>
string(REPLACE "^^" ";" ARGS "${ARGS}")
file(MAKE_DIRECTORY "${WORK}")
string(REPEAT " " 4094 _pad4094)
if(INPUT STREQUAL "long_comment")
  # The 4096th character of the comment line starts "9,9,9": a reader that cuts lines at
  # 4095 characters reads it as a fourth waypoint (finding 1).
  file(WRITE "${WORK}/long_comment.csv" "0,0,1\n1,0,1\n#${_pad4094}9,9,9\n2,0,1\n")
elseif(INPUT STREQUAL "long_line")
  # One waypoint on a 6000-character line (blanks inside the fields' padding).
  string(REPEAT " " 6000 _pad6000)
  file(WRITE "${WORK}/long_line.csv" "0,0,1\n1,${_pad6000}0,1\n2,0,1\n")
elseif(INPUT STREQUAL "crlf")
  file(WRITE "${WORK}/crlf.csv" "0,0,1\r\n1,0,1 # a comment\r\n\r\n2,0,1\r\n")
endif()
if(DEFINED INPUT)
  list(PREPEND ARGS "${WORK}/${INPUT}.csv")
endif()

set(_cmd ${PROG} ${ARGS})
if(DEFINED ULIMIT_F)
  list(JOIN _cmd "\" \"" _joined)
  set(_cmd /bin/sh -c "ulimit -f ${ULIMIT_F} && exec \"${_joined}\"")
endif()
if(DEFINED STDOUT_FILE)
  execute_process(COMMAND ${_cmd} RESULT_VARIABLE rc OUTPUT_FILE "${STDOUT_FILE}" ERROR_VARIABLE err TIMEOUT 120)
  set(out "")
else()
  execute_process(COMMAND ${_cmd} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err TIMEOUT 120)
endif()
if(NOT rc STREQUAL "${EXPECT_RC}")
  message(FATAL_ERROR "exit code '${rc}', expected ${EXPECT_RC}\nstderr: ${err}")
endif()
if(DEFINED EXPECT_ERR)
  string(STRIP "${err}" _e)
  string(FIND "${_e}" "\n" _nl)
  if(NOT err MATCHES "${EXPECT_ERR}" OR NOT _nl EQUAL -1 OR NOT out STREQUAL "")
    message(FATAL_ERROR "expected one stderr line matching '${EXPECT_ERR}' and no stdout, got\n"
                        "stderr: ${err}\nstdout: ${out}")
  endif()
  message(STATUS "stderr: ${_e}")
endif()
if(DEFINED SEGMENTS)
  string(JSON n ERROR_VARIABLE json_error LENGTH "${out}" segment_times)
  if(json_error OR NOT n EQUAL SEGMENTS)
    message(FATAL_ERROR "segment_times has '${n}' entries, expected ${SEGMENTS} ${json_error}\n${out}")
  endif()
  string(FIND "${out}" "null" _null)
  if(NOT _null EQUAL -1)
    message(FATAL_ERROR "the JSON holds a null:\n${out}")
  endif()
endif()
