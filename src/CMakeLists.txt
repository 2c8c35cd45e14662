# Compiled parts of flatrate. Each library is exported as an optional component of the
# package (find_package(flatrate COMPONENTS urdf fit c plant)).
set(FLATRATE_EXPORTED_COMPONENTS "" CACHE INTERNAL "")
macro(flatrate_export component target)
  install(TARGETS ${target} EXPORT flatrate-${component}Targets
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  set(FLATRATE_EXPORTED_COMPONENTS ${FLATRATE_EXPORTED_COMPONENTS} ${component} CACHE INTERNAL "")
endmacro()

# --- flatrate::urdf — the file loaders: vehicles from URDF (urdfdom + tinyxml2 for the
# plugin blocks) and the waypoint CSV reader (flatrate/waypoints.hpp, no extra dependency).
find_package(urdfdom REQUIRED)
find_package(tinyxml2 REQUIRED)
add_library(flatrate_urdf STATIC urdf_geometry.cpp waypoints.cpp k_file.cpp)
add_library(flatrate::urdf ALIAS flatrate_urdf)
set_target_properties(flatrate_urdf PROPERTIES EXPORT_NAME urdf)
target_link_libraries(flatrate_urdf PUBLIC flatrate::flatrate
  PRIVATE urdfdom::urdfdom_model tinyxml2::tinyxml2)
flatrate_warnings(flatrate_urdf)
flatrate_export(urdf flatrate_urdf)

# --- flatrate::fit — batch parameter fitting (Ceres) ----------------------------------------
find_package(Ceres REQUIRED)
add_library(flatrate_fit STATIC fit.cpp identify.cpp)
add_library(flatrate::fit ALIAS flatrate_fit)
set_target_properties(flatrate_fit PROPERTIES EXPORT_NAME fit)
target_link_libraries(flatrate_fit PUBLIC flatrate::flatrate PRIVATE Ceres::ceres)
flatrate_warnings(flatrate_fit)
flatrate_export(fit flatrate_fit)

# --- flatrate::c — the C ABI (flatrate.h), a shared library any language can load --------
# The plant adds its simulation functions (flatrate_sim.h) to this same library from
# plant/ (DESIGN.md section 2); this file never includes plant code.
add_library(flatrate_c SHARED c_api.cpp c_api_trajectory.cpp c_api_vehicle.cpp c_api_autopilot.cpp)
add_library(flatrate::c ALIAS flatrate_c)
set_target_properties(flatrate_c PROPERTIES EXPORT_NAME c OUTPUT_NAME flatrate_c
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
target_compile_definitions(flatrate_c PRIVATE FLATRATE_C_BUILDING FLATRATE_VERSION_STRING="${PROJECT_VERSION}")
# flatrate::urdf (static, PIC) is linked in privately: vehicles from URDF need no extra
# library at the caller's side.
target_link_libraries(flatrate_c PUBLIC flatrate::flatrate PRIVATE flatrate::urdf)
target_link_options(flatrate_c PRIVATE "LINKER:--version-script=${CMAKE_CURRENT_SOURCE_DIR}/c_api_exports.map")
set_property(TARGET flatrate_c APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/c_api_exports.map)
flatrate_warnings(flatrate_c)
flatrate_export(c flatrate_c)
