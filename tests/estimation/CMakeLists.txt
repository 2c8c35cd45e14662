# State estimation: the pose EKF (include/flatrate/estimation/pose_ekf.hpp).
flatrate_add_gtest(pose_ekf_test SOURCES pose_ekf_test.cpp)
