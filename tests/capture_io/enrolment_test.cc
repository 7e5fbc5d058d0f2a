// The enrolment script (capture/strain/enrolment.h): the 20 expressions determine the upper-face
// map (rank 8 over the upper channels, each side separately), the schedule and prompts follow the
// timing, and the simulated person performs exactly the targets during each hold.
#include "facecast/capture/strain/enrolment.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <set>
#include <string>

#include "facecast/shared/channels.h"

namespace facecast::capture::strain {
namespace {

TEST(EnrolmentTest, TwentyDistinctExpressionsOnRealChannels) {
  std::set<std::string_view> names;
  for (const EnrolmentExpression& e : EnrolmentExpressions()) {
    EXPECT_TRUE(names.insert(e.name).second) << e.name;
    EXPECT_FALSE(e.facs.empty());
    EXPECT_FALSE(e.prompt.empty());
    int listed = 0;
    for (const auto& [channel, weight] : e.targets) {
      if (channel.empty()) continue;
      ++listed;
      EXPECT_TRUE(ChannelIndex(channel).has_value()) << e.name << ": " << channel;
      EXPECT_GT(weight, 0.0);
      EXPECT_LE(weight, 1.0);
    }
    // No target lost on the way into the vector.
    EXPECT_EQ((e.Vector().array() != 0.0).count(), listed) << e.name;
  }
  EXPECT_EQ(names.size(), 20u);
  EXPECT_EQ(EnrolmentExpressions()[0].Vector(), FaceVector::Zero());  // Neutral first.
}

TEST(EnrolmentTest, DeterminesEveryUpperChannelOnEachSide) {
  // The upper-face targets of the 20 expressions span all 8 upper channels: the training data
  // excites every direction the strain map must learn, left and right apart (symmetric poses alone
  // leave the left-right differences unobserved; capture/strain/README.md).
  Eigen::Matrix<double, kEnrolmentExpressionCount, kUpperChannelCount> upper;
  for (int e = 0; e < kEnrolmentExpressionCount; ++e) {
    upper.row(e) = EnrolmentExpressions()[static_cast<std::size_t>(e)]
                       .Vector()
                       .head<kUpperChannelCount>()
                       .transpose();
  }
  Eigen::FullPivLU<Eigen::MatrixXd> lu(upper);
  EXPECT_EQ(lu.rank(), kUpperChannelCount);
  for (int c = 0; c < kUpperChannelCount; ++c) {
    EXPECT_GE((upper.col(c).array() > 0).count(), 1) << kChannels[c].name;
  }
  // Every lower channel appears somewhere too, except the sideways mouth shifts (mouthLeft,
  // mouthRight), which no FACS expression makes.
  for (int c = kFirstLowerChannel; c < kChannelCount; ++c) {
    bool driven = false;
    for (const EnrolmentExpression& e : EnrolmentExpressions()) driven |= e.Vector()(c) > 0;
    const std::string_view name = kChannels[c].name;
    EXPECT_EQ(driven, name != "mouthLeft" && name != "mouthRight") << name;
  }
}

TEST(EnrolmentTest, ScheduleAndPromptsFollowTheTiming) {
  EnrolmentTiming timing;
  timing.countdown_s = 2;
  timing.hold_s = 3;
  timing.rest_s = 1;
  std::string why;
  ASSERT_TRUE(timing.IsValid(&why));
  const auto schedule = EnrolmentSchedule(timing);
  ASSERT_EQ(schedule.size(), 20u);
  for (std::size_t i = 0; i < schedule.size(); ++i) {
    EXPECT_EQ(schedule[i].expression, static_cast<int>(i));
    EXPECT_DOUBLE_EQ(schedule[i].countdown_start_s, 6.0 * static_cast<double>(i));
    EXPECT_DOUBLE_EQ(schedule[i].hold_start_s - schedule[i].countdown_start_s, 2.0);
    EXPECT_DOUBLE_EQ(schedule[i].hold_end_s - schedule[i].hold_start_s, 3.0);
    EXPECT_DOUBLE_EQ(schedule[i].end_s - schedule[i].hold_end_s, 1.0);
  }
  EXPECT_DOUBLE_EQ(schedule.back().end_s, 120.0);

  auto at = [&schedule](double t) { return EnrolmentPromptAt(schedule, t); };
  EXPECT_EQ(at(0.5).phase, EnrolmentPhase::kCountdown);
  EXPECT_EQ(at(0.5).step, 0);
  EXPECT_DOUBLE_EQ(at(0.5).seconds_left, 1.5);
  EXPECT_EQ(at(6 * 7 + 2.5).phase, EnrolmentPhase::kHold);
  EXPECT_EQ(at(6 * 7 + 2.5).step, 7);
  EXPECT_DOUBLE_EQ(at(6 * 7 + 2.5).seconds_left, 2.5);
  EXPECT_EQ(at(6 * 7 + 5.25).phase, EnrolmentPhase::kRest);
  EXPECT_EQ(at(120.0).phase, EnrolmentPhase::kDone);
  EXPECT_EQ(at(120.0).step, -1);

  std::array<char, 160> line{};
  std::string text(line.data(), FormatEnrolmentPrompt(schedule, at(6 * 7 + 0.2), line));
  EXPECT_EQ(text, "[ 8/20] next: smile (AU6+AU12) in 2 - smile broadly, with the eyes too");
  text.assign(line.data(), FormatEnrolmentPrompt(schedule, at(6 * 7 + 2.5), line));
  EXPECT_EQ(text, "[ 8/20] HOLD smile  2.5 s");
  text.assign(line.data(), FormatEnrolmentPrompt(schedule, at(6 * 7 + 5.5), line));
  EXPECT_EQ(text, "[ 8/20] relax");
  text.assign(line.data(), FormatEnrolmentPrompt(schedule, at(500), line));
  EXPECT_EQ(text, "done: all 20 expressions recorded");
  std::array<char, 8> small{};
  EXPECT_EQ(FormatEnrolmentPrompt(schedule, at(0.5), small), 7u);  // Cut, terminated.

  timing.hold_s = 0.1;
  EXPECT_FALSE(timing.IsValid(&why));
  EXPECT_NE(why.find("hold"), std::string::npos);
}

TEST(EnrolmentTest, TheSimulatedPersonPerformsTheTargetsDuringEachHold) {
  const EnrolmentTiming timing;  // 3 + 4 + 1.5 s per expression.
  const auto schedule = EnrolmentSchedule(timing);
  const double rate = 100;
  const double ramp = 0.4;
  const Performance p = EnrolmentPerformance(schedule, rate, ramp);
  ASSERT_EQ(p.time_s.size(), static_cast<std::size_t>(170 * rate) + 1);
  ASSERT_EQ(p.face.size(), p.time_s.size());
  const auto frame = [&](double t) {
    return p.face[static_cast<std::size_t>(std::llround(t * rate))];
  };
  for (const EnrolmentStep& s : schedule) {
    const FaceVector target =
        EnrolmentExpressions()[static_cast<std::size_t>(s.expression)].Vector();
    EXPECT_EQ(frame(s.countdown_start_s + 1.0), FaceVector::Zero());  // Neutral while counting.
    EXPECT_TRUE(frame(0.5 * (s.hold_start_s + s.hold_end_s)).isApprox(target, 1e-12) ||
                target.isZero());
    EXPECT_TRUE((frame(s.hold_start_s + 0.5 * ramp) - 0.5 * target).isZero(1e-9));  // Halfway.
    EXPECT_TRUE((frame(s.hold_end_s + ramp) - FaceVector::Zero()).isZero(1e-12));
    // Monotone ease-in.
    for (double t = s.hold_start_s; t < s.hold_start_s + ramp; t += 1 / rate) {
      EXPECT_TRUE((frame(t + 1 / rate) - frame(t)).minCoeff() >= -1e-12);
    }
  }
  EXPECT_TRUE(EnrolmentPerformance({}, rate).time_s.empty());
}

}  // namespace
}  // namespace facecast::capture::strain
