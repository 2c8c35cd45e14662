# Plant tests (issue 5). The test files include only flatrate's plant headers, which carry
# no Simbody header (pimpl), so they need no SIMBODY flag.
flatrate_add_gtest(plant_test SOURCES multirotor_plant_test.cpp LIBS flatrate::plant)
