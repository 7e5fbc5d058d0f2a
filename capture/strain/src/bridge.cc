#include "facecast/capture/strain/bridge.h"

#include <cmath>

#include "facecast/capture/strain/types.h"

namespace facecast::capture::strain {

const char* TerminationName(Termination termination) {
  switch (termination) {
    case Termination::kConverged:
      return "converged";
    case Termination::kMaxIterations:
      return "max_iterations";
  }
  return "unknown";
}

double BridgeConfig::lsb_v() const { return 2.0 * full_scale_v() / std::ldexp(1.0, adc_bits); }

const char* SignalUnitName(SignalUnit unit) {
  switch (unit) {
    case SignalUnit::kVolts:
      return "volts";
    case SignalUnit::kStrain:
      return "strain";
    case SignalUnit::kCurvature:
      return "curvature";
  }
  return "unknown";
}

bool ParseSignalUnit(std::string_view word, SignalUnit* unit) {
  for (SignalUnit u : {SignalUnit::kVolts, SignalUnit::kStrain, SignalUnit::kCurvature}) {
    if (word == SignalUnitName(u)) {
      *unit = u;
      return true;
    }
  }
  return false;
}

double StrainToVoltage(double strain, const BridgeConfig& bridge) {
  const double gf = bridge.gauge_factor;
  return bridge.excitation_v * (-(gf * strain / 4.0) / (1.0 + gf * strain / 2.0));
}

double VoltageToStrain(double volts, const BridgeConfig& bridge) {
  const double r = volts / bridge.excitation_v;
  return -4.0 * r / (bridge.gauge_factor * (1.0 + 2.0 * r));
}

double StrainToCurvature(double strain, const BridgeConfig& bridge) {
  return 2.0 * strain / bridge.thickness_m;
}

double CurvatureToStrain(double curvature, const BridgeConfig& bridge) {
  return curvature * bridge.thickness_m / 2.0;
}

double VoltageToSignal(double volts, SignalUnit unit, const BridgeConfig& bridge) {
  switch (unit) {
    case SignalUnit::kVolts:
      return volts;
    case SignalUnit::kStrain:
      return VoltageToStrain(volts, bridge);
    case SignalUnit::kCurvature:
      return StrainToCurvature(VoltageToStrain(volts, bridge), bridge);
  }
  return volts;
}

bool AtRail(double volts, const BridgeConfig& bridge) {
  return std::abs(volts) >= 0.99 * bridge.full_scale_v();
}

}  // namespace facecast::capture::strain
