# Every public header of the core compiles on its own (self-contained), under C++20, with
# -fno-exceptions -fno-rtti, as an autopilot would include it. C++17 is what every other
# test uses. This is a build check: a header that fails here fails `make test`.
file(GLOB_RECURSE _flatrate_headers RELATIVE ${PROJECT_SOURCE_DIR}/include
  ${PROJECT_SOURCE_DIR}/include/flatrate/*.hpp)
set(_sources "")
foreach(_h IN LISTS _flatrate_headers)
  string(MAKE_C_IDENTIFIER ${_h} _id)
  set(_src ${CMAKE_CURRENT_BINARY_DIR}/${_id}.cpp)
  set(_content "#include \"${_h}\"\n#include \"${_h}\"  // include guards hold\n")
  if(EXISTS ${_src})
    file(READ ${_src} _old)
  else()
    set(_old "")
  endif()
  if(NOT _old STREQUAL _content)
    file(WRITE ${_src} ${_content})
  endif()
  list(APPEND _sources ${_src})
endforeach()
# The C header must compile as C.
set(_csrc ${CMAKE_CURRENT_BINARY_DIR}/flatrate_h.c)
file(WRITE ${_csrc} "#include \"flatrate/flatrate.h\"\nint flatrate_header_check(void) { return FLATRATE_OK; }\n")
add_library(header_check_cxx20 OBJECT ${_sources} ${_csrc})
target_link_libraries(header_check_cxx20 PRIVATE flatrate::flatrate)
set_target_properties(header_check_cxx20 PROPERTIES CXX_STANDARD 20 CXX_STANDARD_REQUIRED ON)
target_compile_options(header_check_cxx20 PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti>)
flatrate_warnings(header_check_cxx20)
