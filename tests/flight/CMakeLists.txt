# Closed-loop flight tests (issue 6): the runner flies the paper's experiments on the Simbody
# plant. flight.hpp includes no Simbody header, so no SIMBODY flag is needed.
flatrate_add_gtest(flight_test SOURCES flight_test.cpp LIBS flatrate::plant)
