#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <utility>
#include <vector>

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

TEST(Context, MatchesOpenCvInterArea) {
  OccupancyGrid g(60, 70);
  std::uint32_t state = 12345;
  const std::int8_t values[] = {kFree, kFree, kOccupied, kUnknown, 40};
  for (auto& v : g.storage()) v = values[((state = state * 1664525u + 1013904223u) >> 16) % 5];
  for (const auto& [window, size] : std::vector<std::pair<int, int>>{{50, 16}, {37, 11}, {20, 20}, {13, 40}, {7, 3}}) {
    const Point center(33.3, 29.8);
    Grid<float> ours = render_context(g.view(), center, window, size);
    const int row0 = context_window_origin(center.y(), window), col0 = context_window_origin(center.x(), window);
    cv::Mat patch(window, window, CV_32FC1, cv::Scalar(0.0f));
    for (int r = 0; r < window; ++r)
      for (int c = 0; c < window; ++c)
        if (g.view().contains(row0 + r, col0 + c)) patch.at<float>(r, c) = context_value(g(row0 + r, col0 + c));
    cv::Mat want;
    cv::resize(patch, want, cv::Size(size, size), 0.0, 0.0, cv::INTER_AREA);
    for (int r = 0; r < size; ++r)
      for (int c = 0; c < size; ++c) EXPECT_NEAR(ours(r, c), want.at<float>(r, c), 1e-5) << window << " " << size;
  }
}

TEST(Context, KeepObstaclesMarksPixelsHoldingAnOccupiedCell) {
  OccupancyGrid g(16, 16, kFree);
  for (int r = 0; r < 16; ++r) g(r, 5) = kOccupied;  // a wall one cell thick
  // Integer factor 4: pixel column 1 holds the wall (cells 4..7); its mean is 0.5, kept as -1.
  Grid<float> mean = render_context(g.view(), Point(8.0, 8.0), 16, 4);
  Grid<float> kept = render_context(g.view(), Point(8.0, 8.0), 16, 4, true);
  for (int i = 0; i < 4; ++i) {
    EXPECT_FLOAT_EQ(mean(i, 1), 0.5f);
    EXPECT_FLOAT_EQ(kept(i, 1), -1.0f);
    for (int j : {0, 2, 3}) EXPECT_FLOAT_EQ(kept(i, j), mean(i, j));
  }
  // Fractional factor 16 / 5 = 3.2: pixel j covers cells [3.2 j, 3.2 (j + 1)); cell 5 lies in pixel 1 only.
  Grid<float> frac = render_context(g.view(), Point(8.0, 8.0), 16, 5, true);
  Grid<float> frac_mean = render_context(g.view(), Point(8.0, 8.0), 16, 5);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) EXPECT_FLOAT_EQ(frac(i, j), j == 1 ? -1.0f : frac_mean(i, j));
  // Nothing occupied: the flag changes nothing; one cell per pixel: the cell is already -1.
  OccupancyGrid open(16, 16, kFree);
  Grid<float> a = render_context(open.view(), Point(8.0, 8.0), 16, 5), b = render_context(open.view(), Point(8.0, 8.0), 16, 5, true);
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) EXPECT_FLOAT_EQ(a(i, j), b(i, j));
  Grid<float> same = render_context(g.view(), Point(8.0, 8.0), 16, 16, true);
  EXPECT_FLOAT_EQ(same(0, 5), -1.0f);
  EXPECT_FLOAT_EQ(same(0, 4), 1.0f);
}
