# Example programs: one idea each. Installed as flatrate-<name>.
# flatrate_add_example(<name> <source> [LIBS...]) -> executable flatrate-<name>
function(flatrate_add_example name source)
  add_executable(flatrate-${name} ${source})
  target_link_libraries(flatrate-${name} PRIVATE flatrate::flatrate ${ARGN})
  target_compile_definitions(flatrate-${name} PRIVATE FLATRATE_VERSION="${PROJECT_VERSION}")
  # cli.hpp (the option table of every program) parses numbers with src/parse_number.hpp.
  target_include_directories(flatrate-${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  flatrate_warnings(flatrate-${name})
  flatrate_use_instances(flatrate-${name})
  install(TARGETS flatrate-${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

# --- trajectory (issue 3) ---
flatrate_add_example(plan plan.cpp flatrate::urdf)  # the waypoint reader (flatrate/waypoints.hpp)
# --- controller, allocation, URDF (issue 4) ---
flatrate_add_example(vehicle vehicle.cpp flatrate::urdf)
# --- plant (issue 5) ---
# --- flight (issue 6) ---
if(TARGET flatrate::plant)
  flatrate_add_example(fly fly.cpp flatrate::plant)
  # --- the LCM bridge (issue 10, docs/lcm.md): the plant and the autopilot as processes ---
  flatrate_add_example(sim sim.cpp flatrate::plant)
  flatrate_add_example(autopilot autopilot.cpp flatrate::plant)
endif()
# --- identification (issue 11) ---
flatrate_add_example(identify identify.cpp flatrate::fit flatrate::urdf)
