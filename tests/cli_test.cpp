#include <gtest/gtest.h>

#include <cstdlib>

TEST(Cli, HelpExitsZero) {
  const char* bin = std::getenv("PSM_BINARY");
  ASSERT_NE(bin, nullptr);
  EXPECT_EQ(std::system((std::string(bin) + " --help > /dev/null").c_str()), 0);
}
