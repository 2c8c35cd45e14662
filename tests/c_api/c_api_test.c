/* The C ABI called from C: every assertion prints what failed and the test exits 1. */
#include <stdio.h>
#include <string.h>

#include "flatrate/flatrate.h"

static int failures = 0;
#define CHECK(cond)                                                    \
  do {                                                                 \
    if (!(cond)) {                                                     \
      fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
      ++failures;                                                      \
    }                                                                  \
  } while (0)

int main(void) {
  CHECK(strcmp(flatrate_version(), FLATRATE_EXPECTED_VERSION) == 0);
  CHECK(strcmp(flatrate_last_error(), "") == 0);
  CHECK(strcmp(flatrate_status_name(FLATRATE_OK), "ok") == 0);
  CHECK(strcmp(flatrate_status_name(FLATRATE_INVALID_ARGUMENT), "invalid argument") == 0);
  CHECK(strcmp(flatrate_status_name(12345), "unknown status") == 0);
  if (failures == 0) printf("c_api_test: all checks passed\n");
  return failures == 0 ? 0 : 1;
}
