#include <core/clock.h>
#include <gtest/gtest.h>

TEST(ManualClock, MovesOnlyWhenTold) {
  palpation::ManualClock c(1.5);
  EXPECT_DOUBLE_EQ(c.now_s(), 1.5);
  c.advance_s(0.033);
  EXPECT_NEAR(c.now_s(), 1.533, 1e-9);
  c.set_s(10.0);
  EXPECT_DOUBLE_EQ(c.now_s(), 10.0);
}

TEST(MonotonicClock, NeverGoesBack) {
  palpation::MonotonicClock c;
  double prev = c.now_s();
  for (int i = 0; i < 1000; ++i) {
    double t = c.now_s();
    ASSERT_GE(t, prev);
    prev = t;
  }
}
