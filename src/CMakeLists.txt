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
# Debian's Ceres package config imports only libceres.a, whose objects carry their own
# instances of Eigen's templates (JacobiSVD, ...), built without ASan. Under ASan, Eigen uses its
# hand-made aligned allocator instead of malloc (Eigen/src/Core/util/Memory.h: no
# EIGEN_GLIBC_MALLOC_ALREADY_ALIGNED with __SANITIZE_ADDRESS__), so a binary that links both
# keeps one copy of each template for both: Ceres's allocates with malloc, ours frees with
# Eigen's hand-made free, which reads the 8 bytes before the block (ASan's heap-buffer-overflow
# in identify_test, inside control_rank). The sanitizer build therefore links libceres.so, where
# Ceres's instances stay inside Ceres.
if(FLATRATE_SANITIZE MATCHES "address")
  find_library(FLATRATE_CERES_SHARED NAMES libceres.so ceres)
  if(NOT FLATRATE_CERES_SHARED)
    message(FATAL_ERROR "FLATRATE_SANITIZE=${FLATRATE_SANITIZE} needs the shared libceres.so (see the comment above)")
  endif()
  target_include_directories(flatrate_fit SYSTEM PRIVATE $<TARGET_PROPERTY:Ceres::ceres,INTERFACE_INCLUDE_DIRECTORIES>)
  target_link_libraries(flatrate_fit PUBLIC flatrate::flatrate PRIVATE ${FLATRATE_CERES_SHARED} glog::glog gflags)
else()
  target_link_libraries(flatrate_fit PUBLIC flatrate::flatrate PRIVATE Ceres::ceres)
endif()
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
flatrate_use_instances(flatrate_c)
flatrate_export(c flatrate_c)
