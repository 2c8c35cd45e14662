# The LCM messages of the bridge (DESIGN.md 4.7, docs/lcm.md): package flatrate, generated
# at build time with lcm-gen into the build tree, C++ (header-only, needs only
# lcm/lcm_coretypes.h) and Python (the PyPI `lcm` package reads them).
#   ${FLATRATE_LCM_CPP_DIR}/flatrate/<type>.hpp     target flatrate_lcm_messages (INTERFACE)
#   ${FLATRATE_LCM_PYTHON_DIR}/flatrate/<type>.py   (python/flatrate adds it to its package path)
set(_types imu_t pose_t rotor_speeds_t rotor_command_t state_t reference_t autopilot_status_t waypoints_t)
set(FLATRATE_LCM_CPP_DIR ${PROJECT_BINARY_DIR}/lcmtypes/cpp CACHE INTERNAL "")
set(FLATRATE_LCM_PYTHON_DIR ${PROJECT_BINARY_DIR}/python CACHE INTERNAL "")
set(_lcm_files "")
set(_outputs "")
foreach(_t IN LISTS _types)
  list(APPEND _lcm_files ${CMAKE_CURRENT_SOURCE_DIR}/${_t}.lcm)
  list(APPEND _outputs ${FLATRATE_LCM_CPP_DIR}/flatrate/${_t}.hpp ${FLATRATE_LCM_PYTHON_DIR}/flatrate/${_t}.py)
endforeach()
add_custom_command(OUTPUT ${_outputs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${FLATRATE_LCM_CPP_DIR} ${FLATRATE_LCM_PYTHON_DIR}
  COMMAND ${LCM_GEN_EXECUTABLE} --cpp --cpp-std c++11 --cpp-hpath ${FLATRATE_LCM_CPP_DIR}
          --python --ppath ${FLATRATE_LCM_PYTHON_DIR} ${_lcm_files}
  DEPENDS ${_lcm_files}
  COMMENT "lcm-gen: flatrate messages (C++, Python)")
add_custom_target(flatrate_lcm_gen DEPENDS ${_outputs})
add_library(flatrate_lcm_messages INTERFACE)
add_dependencies(flatrate_lcm_messages flatrate_lcm_gen)
# SYSTEM: the generated code is not ours (its warnings stay out of -Werror).
target_include_directories(flatrate_lcm_messages SYSTEM INTERFACE ${FLATRATE_LCM_CPP_DIR} ${LCM_INCLUDE_DIR})
# Installed: the generated C++ headers beside flatrate's (lcm_messages.hpp includes them) and
# the .lcm sources, for users who generate other languages.
install(DIRECTORY ${FLATRATE_LCM_CPP_DIR}/flatrate DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
install(FILES ${_lcm_files} DESTINATION ${CMAKE_INSTALL_DATADIR}/flatrate/lcm)
