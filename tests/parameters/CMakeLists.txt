# Parameter estimation (paper Sec. III-D): the header-only estimators and the Ceres batch fit.
flatrate_add_gtest(parameters_test SOURCES thrust_estimator_test.cpp rate_gain_ekf_test.cpp)
flatrate_add_gtest(fit_test SOURCES fit_test.cpp LIBS flatrate::fit)
