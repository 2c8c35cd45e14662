// Placeholder until the batch fit lands; replaced in the same session.
#include "flatrate/status.hpp"
namespace flatrate {
int fit_placeholder() { return 0; }
}  // namespace flatrate
