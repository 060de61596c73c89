#include <gtest/gtest.h>

#include "common/types.hpp"
#include "common/version.hpp"

TEST(Common, RequireShapeNamesArgument) {
  ea::RowMatrixXd m(2, 3);
  EXPECT_NO_THROW(ea::require_shape(m, 2, 3, "x"));
  try {
    ea::require_shape(m, -1, 4, "x");
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("x: expected shape (B, 4), got (2, 3)"), std::string::npos);
  }
}

TEST(Common, RequireFinite) {
  ea::RowMatrixXd m = ea::RowMatrixXd::Zero(2, 2);
  EXPECT_NO_THROW(ea::require_finite(m, "m"));
  m(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ea::require_finite(m, "m"), std::invalid_argument);
}

TEST(Common, Version) { EXPECT_EQ(ea::version(), "0.1.0"); }

// ---------------------------------------------------------------- HelperThread back-off (issue 16)
#include <chrono>
#include <thread>

#include "common/helper_thread.hpp"

// main() takes no time, so the caller always waits for side() longer than side() runs on the helper
// (by the pick-up and hand-back latency): every run is a strike. After kStrikes runs the next
// kBackoffRuns run on the caller alone (the helper's count stands still), then the helper is tried
// again. Every run executes both tasks exactly once, on whichever thread.
TEST(HelperThread, BacksOffWhenTheHandOffDoesNotPayAndRetriesLater) {
  ea::HelperThread helper;
  int mains = 0, sides = 0;
  auto main_task = [&] { ++mains; };
  auto side_task = [&] {
    std::this_thread::sleep_for(std::chrono::microseconds(200));
    ++sides;
  };
  constexpr int kStrikes = ea::HelperThread::kStrikes, kBackoff = ea::HelperThread::kBackoffRuns;
  for (int i = 0; i < kStrikes; ++i) helper.run(main_task, side_task);
  EXPECT_EQ(helper.runs_backed_off(), 0);
  const long on_helper = helper.tasks_on_helper();
  for (int i = 0; i < kBackoff; ++i) helper.run(main_task, side_task);
  EXPECT_EQ(helper.runs_backed_off(), kBackoff);
  EXPECT_EQ(helper.tasks_on_helper(), on_helper);  // none of them woke the helper
  helper.run(main_task, side_task);                // tried again
  EXPECT_EQ(helper.runs_backed_off(), kBackoff);
  EXPECT_EQ(mains, kStrikes + kBackoff + 1);
  EXPECT_EQ(sides, kStrikes + kBackoff + 1);
}

// Exceptions still reach the caller while backing off (main's first).
TEST(HelperThread, BackedOffRunsRethrow) {
  ea::HelperThread helper;
  auto nothing = [] {};
  auto slow = [] { std::this_thread::sleep_for(std::chrono::microseconds(100)); };
  for (int i = 0; i < ea::HelperThread::kStrikes; ++i) helper.run(nothing, slow);
  const long backed = helper.runs_backed_off();
  EXPECT_THROW(helper.run([] { throw std::runtime_error("main"); }, [] { throw std::logic_error("side"); }),
               std::runtime_error);
  EXPECT_THROW(helper.run(nothing, [] { throw std::logic_error("side"); }), std::logic_error);
  EXPECT_EQ(helper.runs_backed_off(), backed + 2);
}
