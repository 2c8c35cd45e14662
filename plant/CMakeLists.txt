# flatrate::plant — the Simbody multicopter plant and its sensors (DESIGN.md 4.6).
# Every file here that includes Simbody headers is compiled with -UNDEBUG
# (flatrate_use_simbody): Debian's Simbody 3.7 was built without NDEBUG.
find_package(Simbody REQUIRED)
add_library(flatrate_plant STATIC
  src/multirotor_plant.cpp
  src/scenario.cpp src/world.cpp src/flight_metrics.cpp src/flight_log.cpp src/flight.cpp src/replanner.cpp
  src/truth_trace.cpp src/lcm_messages.cpp src/transport.cpp src/lcm_transport.cpp
  src/model_error.cpp src/sensor_log.cpp)
add_library(flatrate::plant ALIAS flatrate_plant)
set_target_properties(flatrate_plant PROPERTIES EXPORT_NAME plant)
target_include_directories(flatrate_plant PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(flatrate_plant PUBLIC flatrate::flatrate flatrate::urdf)
target_compile_options(flatrate_plant PRIVATE -UNDEBUG)
target_compile_definitions(flatrate_plant PRIVATE
  FLATRATE_EXAMPLES_DATA_DIR="${PROJECT_SOURCE_DIR}/examples/data")
target_link_libraries(flatrate_plant PRIVATE ${Simbody_LIBRARIES})
# The LCM bridge (DESIGN.md 4.7): the generated messages are a build-tree include only.
target_link_libraries(flatrate_plant PUBLIC LCM::lcm PRIVATE $<BUILD_INTERFACE:flatrate_lcm_messages>)
flatrate_warnings(flatrate_plant)
flatrate_use_instances(flatrate_plant)
install(DIRECTORY include/flatrate DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
flatrate_export(plant flatrate_plant)

# --- flatrate::sim — the simulation C ABI (include/flatrate/flatrate_sim.h), a shared library
# beside libflatrate_c (DESIGN.md section 2: libflatrate_c never includes plant code).
add_library(flatrate_sim SHARED src/c_api_sim.cpp)
add_library(flatrate::sim ALIAS flatrate_sim)
set_target_properties(flatrate_sim PROPERTIES EXPORT_NAME sim OUTPUT_NAME flatrate_sim
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR} POSITION_INDEPENDENT_CODE ON)
target_compile_definitions(flatrate_sim PRIVATE FLATRATE_SIM_BUILDING)
target_link_libraries(flatrate_sim PRIVATE flatrate::plant ${Simbody_LIBRARIES})
target_compile_options(flatrate_sim PRIVATE -UNDEBUG)
target_link_options(flatrate_sim PRIVATE "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/src/sim_exports.map")
set_property(TARGET flatrate_sim APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/sim_exports.map)
flatrate_warnings(flatrate_sim)
flatrate_export(sim flatrate_sim)
