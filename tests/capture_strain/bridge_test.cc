#include "facecast/capture/strain/bridge.h"

#include <gtest/gtest.h>

#include <cmath>

namespace facecast::capture::strain {
namespace {

TEST(Bridge, QuarterBridgeFormulaAtOneMillistrain) {
  BridgeConfig bridge;
  // Vo/Vex = −(GF·ε/4)/(1 + GF·ε/2) with GF = 2, ε = 1e−3: −5e−4/1.001.
  EXPECT_NEAR(StrainToVoltage(1e-3, bridge), 3.3 * (-5e-4 / 1.001), 1e-15);
  EXPECT_NEAR(StrainToVoltage(-1e-3, bridge), 3.3 * (5e-4 / 0.999), 1e-15);
  EXPECT_EQ(StrainToVoltage(0.0, bridge), 0.0);
}

TEST(Bridge, SmallStrainIsLinearToFirstOrder) {
  BridgeConfig bridge;
  const double eps = 1e-6;
  // The relative error of Vo ≈ −Vex·GF·ε/4 is GF·ε/2 = 1e−6.
  EXPECT_NEAR(StrainToVoltage(eps, bridge) / (-bridge.excitation_v * 2.0 * eps / 4.0), 1.0, 1.1e-6);
  EXPECT_GT(std::abs(StrainToVoltage(eps, bridge) / (-bridge.excitation_v * 2.0 * eps / 4.0) - 1),
            0.9e-6);
}

TEST(Bridge, VoltageAndStrainAreInverses) {
  BridgeConfig bridge;
  bridge.gauge_factor = 2.1;
  for (double eps = -5e-3; eps <= 5e-3; eps += 1.7e-4) {
    EXPECT_NEAR(VoltageToStrain(StrainToVoltage(eps, bridge), bridge), eps, 1e-16);
  }
}

TEST(Bridge, CurvatureOfThinBeam) {
  BridgeConfig bridge;  // t = 0.05 mm
  // ε = (t/2)/ρ: ρ = 25 mm gives ε = 0.025e−3 / 25e−3 = 1e−3, so κ = 1/ρ = 40 1/m.
  EXPECT_NEAR(StrainToCurvature(1e-3, bridge), 40.0, 1e-12);
  EXPECT_NEAR(CurvatureToStrain(40.0, bridge), 1e-3, 1e-18);
  const double v = StrainToVoltage(1e-3, bridge);
  EXPECT_NEAR(VoltageToSignal(v, SignalUnit::kCurvature, bridge), 40.0, 1e-9);
  EXPECT_NEAR(VoltageToSignal(v, SignalUnit::kStrain, bridge), 1e-3, 1e-15);
  EXPECT_EQ(VoltageToSignal(v, SignalUnit::kVolts, bridge), v);
}

TEST(Bridge, RailAndUnits) {
  BridgeConfig bridge;
  EXPECT_NEAR(bridge.full_scale_v(), 0.0294 * 3.3, 1e-15);
  EXPECT_TRUE(AtRail(bridge.full_scale_v(), bridge));
  EXPECT_TRUE(AtRail(-bridge.full_scale_v(), bridge));
  EXPECT_FALSE(AtRail(StrainToVoltage(2e-3, bridge), bridge));
  SignalUnit unit = SignalUnit::kVolts;
  EXPECT_TRUE(ParseSignalUnit("curvature", &unit));
  EXPECT_EQ(unit, SignalUnit::kCurvature);
  EXPECT_FALSE(ParseSignalUnit("microstrain", &unit));
}

}  // namespace
}  // namespace facecast::capture::strain
