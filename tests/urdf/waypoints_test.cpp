// Tests of the waypoint CSV reader (include/flatrate/waypoints.hpp, src/waypoints.cpp).
#include "flatrate/waypoints.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "comma_locale.hpp"

namespace flatrate {
namespace {

bool contains(const Error& e, const char* text) { return std::string(e.message.c_str()).find(text) != std::string::npos; }

Eigen::MatrixXd parse_ok(const std::string& text, int dims = 0) {
  Eigen::MatrixXd w;
  const Error e = parse_waypoints_csv(text, "t.csv", &w, dims);
  EXPECT_TRUE(e.ok()) << e.message.c_str();
  return w;
}

TEST(Waypoints, ReadsXyzAndXyzYawColumnsPerWaypoint) {
  const Eigen::MatrixXd w = parse_ok("0,0,1\n1.5, -2e-1 ,3\n");
  ASSERT_EQ(w.rows(), 3);
  ASSERT_EQ(w.cols(), 2);
  EXPECT_EQ(w(0, 1), 1.5);
  EXPECT_EQ(w(1, 1), -0.2);
  EXPECT_EQ(w(2, 0), 1.0);
  const Eigen::MatrixXd y = parse_ok("0,0,1,0.5\n1,0,1,-3.25\n2,0,1,+1\n");
  ASSERT_EQ(y.rows(), 4);
  ASSERT_EQ(y.cols(), 3);
  EXPECT_EQ(y(3, 1), -3.25);
  EXPECT_EQ(y(3, 2), 1.0);
  // Semicolons, and blanks alone when a line has no comma (the flight runner's format).
  const Eigen::MatrixXd s = parse_ok("0;0;1\n1 2\t3\n");
  EXPECT_EQ(s(1, 1), 2.0);
  EXPECT_EQ(s(2, 1), 3.0);
}

TEST(Waypoints, CommentsBlankLinesAndCrlf) {
  const Eigen::MatrixXd w = parse_ok("# header 9,9,9\r\n\r\n0,0,1 # start\r\n   \r\n1,0,1\r\n2,0,1#end");
  ASSERT_EQ(w.cols(), 3);
  EXPECT_EQ(w(0, 2), 2.0);
  EXPECT_EQ(w(2, 2), 1.0);
}

TEST(Waypoints, LinesLongerThan4095CharactersStayOneLine) {
  // Finding 1: a reader with a 4096-byte line buffer read the tail of this comment line
  // ("9,9,9" from character 4096 on) as a waypoint.
  const std::string comment = "#" + std::string(4094, ' ') + "9,9,9\n";
  const Eigen::MatrixXd w = parse_ok("0,0,1\n" + comment + "1,0,1\n");
  EXPECT_EQ(w.cols(), 2);
  EXPECT_EQ(w(0, 1), 1.0);
  // A data line of 100000 characters is one waypoint.
  const Eigen::MatrixXd l = parse_ok("0,0,1\n1," + std::string(100000, ' ') + "2,3\n");
  ASSERT_EQ(l.cols(), 2);
  EXPECT_EQ(l(1, 1), 2.0);
  // The same through a file.
  const std::string path = testing::TempDir() + "/flatrate_waypoints_long.csv";
  {
    std::ofstream f(path, std::ios::binary);
    f << "0,0,1\n" << comment << "1,0,1\n";
  }
  std::vector<Eigen::Vector3d> v;
  const Error e = read_waypoints_csv(path, &v);
  ASSERT_TRUE(e.ok()) << e.message.c_str();
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[1], Eigen::Vector3d(1, 0, 1));
  std::remove(path.c_str());
}

TEST(Waypoints, NonFiniteValuesAreErrorsWithFileAndLine) {
  Eigen::MatrixXd w = Eigen::MatrixXd::Constant(1, 1, 7.0);
  for (const char* bad : {"nan", "NAN", "inf", "-inf", "infinity"}) {
    const Error e = parse_waypoints_csv(std::string("0,0,1\n\n1,") + bad + ",1\n2,0,1\n", "w.csv", &w);
    EXPECT_EQ(e.status, Status::kInvalidArgument) << bad;
    EXPECT_TRUE(contains(e, "w.csv:3:") && contains(e, "not a finite number")) << e.message.c_str();
  }
  const Error big = parse_waypoints_csv("0,0,1\n1e999,0,1\n", "w.csv", &w);
  EXPECT_EQ(big.status, Status::kParseError);
  EXPECT_TRUE(contains(big, "w.csv:2:") && contains(big, "out of the range")) << big.message.c_str();
  EXPECT_EQ(w(0, 0), 7.0);  // untouched on error
}

TEST(Waypoints, MalformedLinesAreParseErrors) {
  Eigen::MatrixXd w;
  struct Case {
    const char* text;
    const char* message;
  };
  const Case cases[] = {{"0,0,1\n1,x,1\n", "t.csv:2: y 'x' is not a number"},
                        {"0,0,1\n1,,1\n", "t.csv:2: field 2 (y) is empty"},
                        {"0,0,1\n1,0\n", "t.csv:2: 2 fields"},
                        {"0,0\n1,0\n", "t.csv:1: expected x,y,z or x,y,z,yaw, got 2 fields"},
                        {"0,0,1\n1,0,1,0\n", "t.csv:2: 4 fields, but the first waypoint has 3"},
                        {"0,0,1\n1,0,1,\n", "t.csv:2: 4 fields"},
                        {"0,0,1\n0x10,0,1\n", "'0x10' is not a number"},
                        {"0,0,1\n1,2.5.1,1\n", "'2.5.1' is not a number"},
                        {"0,0,1\n1,0,1 2\n", "'1 2' is not a number"}};
  for (const Case& c : cases) {
    const Error e = parse_waypoints_csv(c.text, "t.csv", &w);
    EXPECT_EQ(e.status, Status::kParseError) << c.text;
    EXPECT_TRUE(contains(e, c.message)) << "expected '" << c.message << "', got '" << e.message.c_str() << "'";
  }
  const std::string nul = std::string("0,0,1\n1,0") + '\0' + ",1\n";
  EXPECT_EQ(parse_waypoints_csv(nul, "t.csv", &w).status, Status::kParseError);
  // A yaw field where only x, y, z are accepted.
  const Error e = parse_waypoints_csv("0,0,1,0\n1,0,1,0\n", "t.csv", &w, 3);
  EXPECT_EQ(e.status, Status::kParseError);
  EXPECT_TRUE(contains(e, "expected 3 fields (x,y,z), got 4")) << e.message.c_str();
}

TEST(Waypoints, TooFewPointsAndEmptyInput) {
  Eigen::MatrixXd w;
  for (const char* text : {"", "\n\n", "# only a comment\n", "0,0,1\n"}) {
    const Error e = parse_waypoints_csv(text, "t.csv", &w);
    EXPECT_EQ(e.status, Status::kInvalidArgument) << text;
    EXPECT_TRUE(contains(e, "t.csv: need at least 2 waypoints")) << e.message.c_str();
  }
  const std::string path = testing::TempDir() + "/flatrate_waypoints_empty.csv";
  { std::ofstream f(path); }
  EXPECT_EQ(read_waypoints_csv(path, &w).status, Status::kInvalidArgument);
  std::remove(path.c_str());
  const Error missing = read_waypoints_csv(path, &w);
  EXPECT_EQ(missing.status, Status::kIoError);
  EXPECT_TRUE(contains(missing, "flatrate_waypoints_empty.csv")) << missing.message.c_str();
  EXPECT_EQ(parse_waypoints_csv("0,0,1\n1,0,1\n", "t.csv", nullptr).status, Status::kInvalidArgument);
  EXPECT_EQ(parse_waypoints_csv("0,0,1\n1,0,1\n", "t.csv", &w, 2).status, Status::kInvalidArgument);
}

TEST(Waypoints, NumbersIgnoreTheProcessLocale) {
  std::string why;
  test::ScopedCommaLocale comma(&why);
  if (!comma.active()) GTEST_SKIP() << why;
  const Eigen::MatrixXd w = parse_ok("0.5,1.25,2e-3\n1,0,1\n");
  EXPECT_EQ(w(0, 0), 0.5);
  EXPECT_EQ(w(1, 0), 1.25);
  EXPECT_EQ(w(2, 0), 2e-3);
}

}  // namespace
}  // namespace flatrate
