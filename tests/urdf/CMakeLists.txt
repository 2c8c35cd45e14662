flatrate_add_gtest(urdf_test SOURCES urdf_test.cpp LIBS flatrate::urdf)
