// Is the enrolment script enough to train on? The simulated headset performs the 20-expression
// script (EnrolmentPerformance), the per-user model is trained on that alone (plain least squares,
// cross-validated ridge, and with 30 s of free performance appended), and its upper-face error on
// an unseen free performance is compared with the model trained, as `evaluate` does, on a 120 s
// free performance. Simulated subjects only (our own data): the figures say how the script
// compares on the simulator, not on people.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "facecast/capture/strain/enrolment.h"
#include "facecast/capture/strain/pipeline.h"
#include "facecast/capture/strain/simulator.h"

namespace facecast::capture::strain {
namespace {

double UpperRmse(const UserModel& model, const Recording& test) {
  const OnlineMapper mapper(model);
  const std::vector<FaceVector> mapped = MapRecording(mapper, test);
  double sum = 0;
  for (std::size_t i = 0; i < mapped.size(); ++i) {
    sum += (mapped[i] - test.face[i]).head<kUpperChannelCount>().squaredNorm();
  }
  return std::sqrt(sum / static_cast<double>(mapped.size() * kUpperChannelCount));
}

// `a` followed by `b`, b's clock moved to start one sample after a's end.
Recording Append(Recording a, const Recording& b) {
  const double shift = a.time_s.back() + 0.01 - b.time_s.front();
  for (std::size_t i = 0; i < b.size(); ++i) {
    a.time_s.push_back(b.time_s[i] + shift);
    a.volts.push_back(b.volts[i]);
    a.lower.push_back(b.lower[i]);
    a.face.push_back(b.face[i]);
  }
  return a;
}

TEST(EnrolmentTrainingTest, TheScriptTrainsAModelCloseToTheFreePerformanceOne) {
  for (int subject : {0, 1}) {
    SimulatorOptions options;
    options.subject = subject;
    const SimulatedHeadset headset(options);
    const auto schedule = EnrolmentSchedule({});
    const Recording enrolment = headset.Record(EnrolmentPerformance(schedule, 100), 11);
    const Recording reference = headset.Record(ExpressionSequence(100, 12), 12);
    const Recording free = headset.Record(FreePerformance(120, 100, 13), 13);
    const Recording test = headset.Record(FreePerformance(60, 100, 14), 14);

    auto from_script = TrainUserModel(enrolment, reference, {});
    ASSERT_TRUE(from_script.ok()) << from_script.message();
    TrainOptions ridge;
    ridge.linear.ridge_candidates = {1e-4, 1e-3, 1e-2, 1e-1, 1, 10};
    auto script_ridge = TrainUserModel(enrolment, reference, ridge);
    ASSERT_TRUE(script_ridge.ok()) << script_ridge.message();
    const Recording short_free = headset.Record(FreePerformance(30, 100, 15), 15);
    auto script_plus = TrainUserModel(Append(enrolment, short_free), reference, {});
    ASSERT_TRUE(script_plus.ok()) << script_plus.message();
    std::printf("subject %d: script + ridge (lambda %g) %.3f, script + 30 s free %.3f\n", subject,
                script_ridge->linear.ridge, UpperRmse(script_ridge->model, test),
                UpperRmse(script_plus->model, test));
    auto from_free = TrainUserModel(free, reference, {});
    ASSERT_TRUE(from_free.ok()) << from_free.message();
    const double script_rmse = UpperRmse(from_script->model, test);
    const double free_rmse = UpperRmse(from_free->model, test);
    // A model that maps every frame to its mean face, the floor any training must beat.
    FaceVector mean = FaceVector::Zero();
    for (const auto& x : test.face) mean += x;
    mean /= static_cast<double>(test.size());
    double spread = 0;
    for (const auto& x : test.face) {
      spread += (x - mean).head<kUpperChannelCount>().squaredNorm();
    }
    const double constant_rmse =
        std::sqrt(spread / static_cast<double>(test.size() * kUpperChannelCount));
    std::printf(
        "subject %d: upper-face RMSE on a free performance, trained on the 170 s script "
        "%.3f, on 120 s of free performance %.3f, a constant face %.3f\n",
        subject, script_rmse, free_rmse, constant_rmse);
    // Least squares on the script alone is underdetermined (20 poses and their ramps for 28
    // inputs): for subject 0 it is worse than a constant face. Cross-validated ridge makes the
    // script usable: well under the constant face, within 1.6x of 120 s of free performance.
    const double ridge_rmse = UpperRmse(script_ridge->model, test);
    EXPECT_LT(ridge_rmse, script_rmse);
    EXPECT_LT(ridge_rmse, 0.7 * constant_rmse);
    EXPECT_LT(ridge_rmse, 1.6 * free_rmse);
  }
}

}  // namespace
}  // namespace facecast::capture::strain
