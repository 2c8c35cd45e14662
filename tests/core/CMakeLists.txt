flatrate_add_gtest(core_test SOURCES status_test.cpp rotor_geometry_test.cpp time_test.cpp)

# -ffast-math (issue 13, finding 16): finite.hpp's bit test; the guards with
# `-ffast-math -fno-finite-math-only`; plain -ffast-math refused at compile time.
flatrate_add_gtest(finite_test SOURCES finite_test.cpp)
flatrate_add_gtest(fast_math_test SOURCES fast_math_test.cpp)
target_compile_options(fast_math_test PRIVATE -ffast-math -fno-finite-math-only)
add_library(fast_math_refused_tu OBJECT EXCLUDE_FROM_ALL fast_math_refused.cpp)
target_link_libraries(fast_math_refused_tu PRIVATE flatrate::flatrate)
target_compile_options(fast_math_refused_tu PRIVATE -ffast-math)
add_test(NAME fast_math_refused
  COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target fast_math_refused_tu)
# Passes only when the build fails with the #error's advice (the build output is matched).
set_tests_properties(fast_math_refused PROPERTIES LABELS unit
  PASS_REGULAR_EXPRESSION "add -fno-finite-math-only after -ffast-math")
