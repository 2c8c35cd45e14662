# flatrate::plant — the Simbody multicopter plant and its sensors (DESIGN.md 4.6).
# Every file here that includes Simbody headers is compiled with -UNDEBUG
# (flatrate_use_simbody): Debian's Simbody 3.7 was built without NDEBUG.
find_package(Simbody REQUIRED)
add_library(flatrate_plant STATIC
  src/multirotor_plant.cpp
  src/flight.cpp src/flight_baselines.cpp)
add_library(flatrate::plant ALIAS flatrate_plant)
set_target_properties(flatrate_plant PROPERTIES EXPORT_NAME plant)
target_include_directories(flatrate_plant PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(flatrate_plant PUBLIC flatrate::flatrate flatrate::urdf)
target_compile_options(flatrate_plant PRIVATE -UNDEBUG)
target_link_libraries(flatrate_plant PRIVATE ${Simbody_LIBRARIES})
flatrate_warnings(flatrate_plant)
install(DIRECTORY include/flatrate DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
flatrate_export(plant flatrate_plant)
