# Plant tests (issue 5). The test files include only flatrate's plant headers, which carry
# no Simbody header (pimpl), so they need no SIMBODY flag.
flatrate_add_gtest(plant_test SOURCES multirotor_plant_test.cpp LIBS flatrate::plant)
# Model error of the plant's vehicle (issue 11 part 1).
flatrate_add_gtest(model_error_test SOURCES model_error_test.cpp LIBS flatrate::plant)
