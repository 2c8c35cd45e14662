# Allocation tests (issue 4): the allocation matrix from geometry (eq 15-18) and the
# allocator (eq 17, failures, saturation, the hover margin). Shipped URDF models are loaded
# through flatrate::urdf when present. The allocator's two solvers (detail/) have their own.
flatrate_add_gtest(allocation_test SOURCES allocation_matrix_test.cpp allocator_test.cpp allocator_hover_margin_test.cpp
                   vehicle_model_test.cpp
                   LIBS flatrate::urdf)
flatrate_add_gtest(allocation_lp_test SOURCES lp_test.cpp)
flatrate_add_gtest(allocation_box_least_squares_test SOURCES box_least_squares_test.cpp)
flatrate_add_gtest(allocation_column_svd_test SOURCES column_svd_test.cpp)
