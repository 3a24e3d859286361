// FixedVector: capacity is a hard limit that is reported, and non-trivial elements are
// constructed and destroyed exactly once.
#include "stride/core/fixed_vector.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <string>

namespace stride::core {
namespace {

TEST(FixedVectorTest, StartsEmpty) {
  FixedVector<int, 4> v;
  EXPECT_TRUE(v.empty());
  EXPECT_FALSE(v.full());
  EXPECT_EQ(v.size(), 0u);
  EXPECT_EQ(v.capacity(), 4u);
  EXPECT_EQ(v.begin(), v.end());
}

TEST(FixedVectorTest, PushReportsOverflow) {
  FixedVector<int, 3> v;
  EXPECT_TRUE(v.push_back(1));
  EXPECT_TRUE(v.push_back(2));
  EXPECT_TRUE(v.push_back(3));
  EXPECT_TRUE(v.full());
  EXPECT_FALSE(v.push_back(4));
  EXPECT_EQ(v.size(), 3u);
  EXPECT_EQ(v[0], 1);
  EXPECT_EQ(v[2], 3);
}

TEST(FixedVectorTest, EmplaceReturnsElementOrNull) {
  FixedVector<std::string, 2> v;
  std::string* a = v.emplace_back(3, 'a');
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(*a, "aaa");
  EXPECT_EQ(a, &v[0]);
  ASSERT_NE(v.emplace_back("b"), nullptr);
  EXPECT_EQ(v.emplace_back("c"), nullptr);
  EXPECT_EQ(v.size(), 2u);
  EXPECT_EQ(v.back(), "b");
}

TEST(FixedVectorTest, PopAndClear) {
  FixedVector<int, 4> v;
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(v.push_back(i));
  v.pop_back();
  EXPECT_EQ(v.size(), 3u);
  EXPECT_EQ(v.back(), 2);
  EXPECT_TRUE(v.push_back(9));  // room again after pop
  EXPECT_EQ(v.back(), 9);
  v.clear();
  EXPECT_TRUE(v.empty());
  EXPECT_TRUE(v.push_back(5));
  EXPECT_EQ(v.front(), 5);
}

TEST(FixedVectorTest, IteratesInOrder) {
  FixedVector<int, 8> v;
  for (int i = 1; i <= 5; ++i) ASSERT_TRUE(v.push_back(i * 10));
  int sum = 0;
  int expected = 10;
  for (int x : v) {
    EXPECT_EQ(x, expected);
    expected += 10;
    sum += x;
  }
  EXPECT_EQ(sum, 150);
  EXPECT_EQ(v.end() - v.begin(), 5);
}

// Tracks live instances so that leaks and double destruction both show.
struct Tracked {
  static inline int live = 0;
  int value;
  explicit Tracked(int v) : value(v) { ++live; }
  Tracked(const Tracked& o) : value(o.value) { ++live; }
  Tracked(Tracked&& o) noexcept : value(o.value) { ++live; }
  Tracked& operator=(const Tracked&) = default;
  ~Tracked() { --live; }
};

TEST(FixedVectorTest, DestroysNonTrivialElements) {
  Tracked::live = 0;
  {
    FixedVector<Tracked, 4> v;
    ASSERT_NE(v.emplace_back(1), nullptr);
    ASSERT_NE(v.emplace_back(2), nullptr);
    ASSERT_NE(v.emplace_back(3), nullptr);
    EXPECT_EQ(Tracked::live, 3);
    v.pop_back();
    EXPECT_EQ(Tracked::live, 2);
    FixedVector<Tracked, 4> copy = v;
    EXPECT_EQ(Tracked::live, 4);
    EXPECT_EQ(copy[1].value, 2);
    copy.clear();
    EXPECT_EQ(Tracked::live, 2);
    FixedVector<Tracked, 4> moved = std::move(v);
    EXPECT_EQ(moved.size(), 2u);
    EXPECT_EQ(moved[0].value, 1);
  }
  EXPECT_EQ(Tracked::live, 0);
}

TEST(FixedVectorTest, OverflowDoesNotConstruct) {
  Tracked::live = 0;
  FixedVector<Tracked, 1> v;
  ASSERT_NE(v.emplace_back(1), nullptr);
  EXPECT_EQ(v.emplace_back(2), nullptr);
  EXPECT_EQ(Tracked::live, 1);
  EXPECT_EQ(v[0].value, 1);
}

TEST(FixedVectorTest, HoldsMoveOnlyTypes) {
  FixedVector<std::unique_ptr<int>, 2> v;
  ASSERT_TRUE(v.push_back(std::make_unique<int>(7)));
  EXPECT_EQ(*v[0], 7);
}

TEST(FixedVectorTest, StorageIsInline) {
  FixedVector<double, 16> v;
  const auto* self = reinterpret_cast<const unsigned char*>(&v);
  const auto* data = reinterpret_cast<const unsigned char*>(v.data());
  EXPECT_GE(data, self);
  EXPECT_LT(data, self + sizeof(v));
  EXPECT_GE(sizeof(v), 16 * sizeof(double));
}

}  // namespace
}  // namespace stride::core
