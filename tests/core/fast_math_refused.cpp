// Compiled with plain -ffast-math by ctest fast_math_refused, which expects this to fail
// with flatrate/finite.hpp's #error (issue 13, finding 16): under -ffinite-math-only the
// NaN guards of every core header would be folded away.
#include "flatrate/control/position_controller.hpp"
#include "flatrate/polynomial.hpp"

int fast_math_refused_probe(double x) { return flatrate::math::finite(x) ? 1 : 0; }
