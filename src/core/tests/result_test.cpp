#include <core/result.h>
#include <gtest/gtest.h>

using palpation::Result;
using palpation::Status;

TEST(Result, HoldsValue) {
  Result<int> r = 42;
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r, 42);
}

TEST(Result, HoldsErrorMessage) {
  auto r = Result<int>::failure("camera: no such device");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error(), "camera: no such device");
}

TEST(Status, DefaultIsSuccess) {
  Status s;
  EXPECT_TRUE(s.ok());
  Status f = Status::failure("bad");
  EXPECT_FALSE(f.ok());
  EXPECT_EQ(f.error(), "bad");
}
