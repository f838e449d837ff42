// Numbers in text outputs and JSON (common/number_format.hpp): the one rule each writer uses.
#include <gtest/gtest.h>

#include <limits>

#include "common/number_format.hpp"

namespace drumcal {
namespace {

TEST(NumberFormat, SignificantDigitsAndAnEmptyCellForNonFiniteValues) {
  EXPECT_EQ(format_g_or_empty(1.0 / 3.0, 4), "0.3333");
  EXPECT_EQ(format_g_or_empty(20.0, 8), "20");
  EXPECT_EQ(format_g_or_empty(-1.25e-7, 3), "-1.25e-07");
  EXPECT_EQ(format_g_or_empty(std::numeric_limits<double>::quiet_NaN(), 6), "");
  EXPECT_EQ(format_g_or_empty(-std::numeric_limits<double>::infinity(), 6), "");
}

TEST(NumberFormat, JsonNumbersAreNullWhenNotFinite) {
  EXPECT_EQ(json_number(2.5).dump(), "2.5");
  EXPECT_TRUE(json_number(std::numeric_limits<double>::quiet_NaN()).is_null());
  EXPECT_TRUE(json_number(std::numeric_limits<double>::infinity()).is_null());
  EXPECT_TRUE(json_number<nlohmann::ordered_json>(std::numeric_limits<double>::infinity()).is_null());
  EXPECT_EQ(json_number<nlohmann::ordered_json>(-3.0).dump(), "-3.0");
}

}  // namespace
}  // namespace drumcal
