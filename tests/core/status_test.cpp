#include "flatrate/status.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <string>

namespace flatrate {
namespace {

TEST(Status, UsableSeparatesErrorsFromWarnings) {
  EXPECT_TRUE(usable(Status::kOk));
  EXPECT_TRUE(usable(Status::kLimited));
  EXPECT_FALSE(usable(Status::kInvalidArgument));
  EXPECT_FALSE(usable(Status::kInternalError));
}

TEST(Status, EveryStatusHasADistinctName) {
  const Status all[] = {Status::kOk,          Status::kLimited,        Status::kInvalidArgument,
                        Status::kInfeasible,  Status::kNotConverged,   Status::kNumericalError,
                        Status::kIoError,     Status::kParseError,     Status::kNotAvailable,
                        Status::kInternalError};
  for (Status a : all) {
    EXPECT_STRNE(status_name(a), "unknown status");
    for (Status b : all)
      if (a != b) {
        EXPECT_STRNE(status_name(a), status_name(b));
      }
  }
}

TEST(Message, FormatsAndTruncatesWithoutOverflow) {
  Message m;
  EXPECT_TRUE(m.empty());
  m.set("waypoint %d is %s", 3, "not finite");
  EXPECT_STREQ(m.c_str(), "waypoint 3 is not finite");
  const std::string longer(1000, 'x');
  m.set("%s", longer.c_str());
  EXPECT_EQ(std::strlen(m.c_str()), static_cast<std::size_t>(Message::kCapacity - 1));
  m.clear();
  EXPECT_TRUE(m.empty());
}

TEST(Error, MakeErrorCarriesStatusAndText) {
  const Error e = make_error(Status::kInfeasible, "limit %.1f below %d", 2.5, 3);
  EXPECT_EQ(e.status, Status::kInfeasible);
  EXPECT_FALSE(e.ok());
  EXPECT_FALSE(static_cast<bool>(e));
  EXPECT_STREQ(e.message.c_str(), "limit 2.5 below 3");
  EXPECT_TRUE(ok_error().ok());
}

}  // namespace
}  // namespace flatrate
