# State estimation: the pose EKF (include/flatrate/estimation/pose_ekf.hpp).
flatrate_add_gtest(pose_ekf_test SOURCES pose_ekf_test.cpp)
# Replaces global operator new/delete with counting versions: its own binary.
flatrate_add_gtest(pose_ekf_no_heap_test SOURCES pose_ekf_no_heap_test.cpp NOT_SANITIZED)
