#include <gtest/gtest.h>

#include "macronav/context.hpp"

using namespace macronav;

TEST(Context, IdentityWindowMapsValues) {
  OccupancyGrid g(3, 3, kFree);
  g(0, 0) = kOccupied;
  g(1, 2) = kUnknown;
  g(2, 1) = 40;
  Grid<float> out = render_context(g.view(), Point(1.5, 1.5), 3, 3);
  EXPECT_FLOAT_EQ(out(0, 0), -1.0f);
  EXPECT_FLOAT_EQ(out(1, 2), 0.0f);
  EXPECT_FLOAT_EQ(out(2, 1), 0.0f);
  EXPECT_FLOAT_EQ(out(1, 1), 1.0f);
}

TEST(Context, IntegerDownsamplingIsBlockMean) {
  OccupancyGrid g(8, 8, kFree);
  for (int c = 0; c < 8; ++c) g(0, c) = kOccupied;
  g(5, 5) = kUnknown;
  Grid<float> out = render_context(g.view(), Point(4.0, 4.0), 8, 4);
  EXPECT_FLOAT_EQ(out(0, 0), 0.0f);   // one occupied row, one free row
  EXPECT_FLOAT_EQ(out(2, 2), 0.75f);  // three free cells, one unknown
  EXPECT_FLOAT_EQ(out(3, 3), 1.0f);
}

TEST(Context, OutsideTheMapIsUnknownAndUpsamplingRepeats) {
  OccupancyGrid g(4, 4, kFree);
  Grid<float> out = render_context(g.view(), Point(0.5, 0.5), 4, 8);  // window cells -1..2
  EXPECT_FLOAT_EQ(out(0, 0), 0.0f);
  EXPECT_FLOAT_EQ(out(1, 1), 0.0f);
  EXPECT_FLOAT_EQ(out(2, 2), 1.0f);
  EXPECT_FLOAT_EQ(out(7, 7), 1.0f);
  EXPECT_FLOAT_EQ(out(0, 5), 0.0f);
}

TEST(Context, WindowOriginRoundsToCells) {
  EXPECT_EQ(context_window_origin(10.5, 5), 8);
  EXPECT_EQ(context_window_origin(10.5, 4), 9);
  EXPECT_EQ(context_window_origin(10.0, 4), 8);
}

TEST(Context, RejectsBadInput) {
  OccupancyGrid g(4, 4, kFree);
  EXPECT_THROW(render_context(g.view(), Point(0.5, 0.5), 0, 8), InvalidArgument);
  EXPECT_THROW(render_context(g.view(), Point(0.5, 0.5), 4, 0), InvalidArgument);
  EXPECT_THROW(render_context(g.view(), Point(4.5, 0.5), 4, 4), InvalidArgument);
  EXPECT_THROW(render_context(g.view(), Point(0.5, 0.5), kMaxContextSide + 1, 4), InvalidArgument);
}
