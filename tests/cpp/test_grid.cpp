#include <gtest/gtest.h>

#include "macronav/grid.hpp"

using namespace macronav;

TEST(Grid, ThresholdsFollowMapServer) {
  EXPECT_TRUE(is_free(0));
  EXPECT_TRUE(is_free(24));
  EXPECT_FALSE(is_free(25));
  EXPECT_FALSE(is_free(-1));
  EXPECT_TRUE(is_unknown(-1));
  EXPECT_FALSE(is_occupied(64));
  EXPECT_TRUE(is_occupied(65));
  EXPECT_TRUE(is_occupied(100));
  EXPECT_FALSE(is_occupied(-1));
}

TEST(Grid, ViewIndexingIsRowMajor) {
  OccupancyGrid g(3, 4, kUnknown);
  g(1, 2) = kOccupied;
  auto v = g.view();
  EXPECT_EQ(v.index(1, 2), 6u);
  EXPECT_EQ(v.data[6], kOccupied);
  EXPECT_TRUE(v.contains(2, 3));
  EXPECT_FALSE(v.contains(3, 0));
  EXPECT_FALSE(v.contains(0, -1));
  EXPECT_TRUE(v.contains(Point(3.999, 2.999)));
  EXPECT_FALSE(v.contains(Point(4.0, 0.5)));
}

TEST(Grid, RequireInsideRejectsNanAndOutside) {
  OccupancyGrid g(2, 2);
  EXPECT_THROW(require_inside(g.view(), Point(std::nan(""), 0.5), "origin"), InvalidArgument);
  EXPECT_THROW(require_inside(g.view(), Point(-0.1, 0.5), "origin"), InvalidArgument);
  EXPECT_NO_THROW(require_inside(g.view(), Point(1.5, 1.5), "origin"));
}
