flatrate_add_gtest(core_test SOURCES status_test.cpp rotor_geometry_test.cpp)
