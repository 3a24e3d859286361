// Result / Status: a value or an error without exceptions or allocation.
#include "stride/core/error.hpp"

#include <gtest/gtest.h>

#include <string>

namespace stride::core {
namespace {

enum class TestError { kNone, kTimeout, kRange };

Result<int, TestError> parse_positive(int v) {
  if (v <= 0) return Unexpected{TestError::kRange};
  return v;
}

Status<TestError> check(bool ok) {
  if (!ok) return Unexpected{TestError::kTimeout};
  return {};
}

TEST(ResultTest, HoldsValue) {
  const auto r = parse_positive(5);
  ASSERT_TRUE(r);
  EXPECT_TRUE(r.has_value());
  EXPECT_EQ(*r, 5);
  EXPECT_EQ(r.value_or(-1), 5);
}

TEST(ResultTest, HoldsError) {
  const auto r = parse_positive(-5);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), TestError::kRange);
  EXPECT_EQ(r.value_or(-1), -1);
}

TEST(ResultTest, SameValueAndErrorTypeIsUnambiguous) {
  Result<int, int> ok = 3;
  Result<int, int> bad = Unexpected{4};
  ASSERT_TRUE(ok);
  EXPECT_EQ(*ok, 3);
  ASSERT_FALSE(bad);
  EXPECT_EQ(bad.error(), 4);
}

TEST(ResultTest, NonTrivialValue) {
  Result<std::string, TestError> r = std::string("plan");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->size(), 4u);
  std::string moved = std::move(r).value();
  EXPECT_EQ(moved, "plan");
}

TEST(StatusTest, SuccessAndError) {
  EXPECT_TRUE(check(true));
  const auto s = check(false);
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error(), TestError::kTimeout);
}

}  // namespace
}  // namespace stride::core
