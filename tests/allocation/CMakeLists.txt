# Allocation tests (issue 4): the allocation matrix from geometry (eq 15-18) and the
# allocator (eq 17, failures, saturation). Shipped URDF models are loaded through
# flatrate::urdf when present.
flatrate_add_gtest(allocation_test SOURCES allocation_matrix_test.cpp allocator_test.cpp LIBS flatrate::urdf)
