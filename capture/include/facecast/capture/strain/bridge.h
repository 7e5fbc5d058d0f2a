// The physics between a facial movement and a bridge voltage.
//
// Each gauge is a 350 Ω foil gauge (gauge factor GF = 2) in a three-wire quarter Wheatstone bridge
// on an NI 9236 (24-bit, 3.3 V excitation). The three-wire hook-up cancels the lead resistance, so
// the bridge output is
//     Vo / Vex = −(GF·ε/4) / (1 + GF·ε/2)            (tension ε > 0 gives a negative output)
// and, inverted,
//     ε = −4·r / (GF·(1 + 2·r)),   r = Vo / Vex.
// The gauge sits on a thin carrier bent by the liner; for a thin beam in pure bending the surface
// strain is ε = (t/2)/ρ with t the thickness (0.05 mm) and ρ the radius of curvature, so the
// curvature is κ = 1/ρ = 2ε/t (1/m).
//
// All functions are pure, allocation-free and thread-safe.
#pragma once

#include <string_view>

namespace facecast::capture::strain {

struct BridgeConfig {
  double excitation_v = 3.3;  // Vex, volts.
  double gauge_factor = 2.0;  // GF, dimensionless.
  double gauge_resistance_ohm = 350.0;
  double thickness_m = 0.05e-3;  // t of the bending carrier, metres.
  // NI 9236 input range: ±29.4 mV/V of excitation; readings at the rail mean a broken bridge arm.
  double input_range_v_per_v = 29.4e-3;
  int adc_bits = 24;

  double full_scale_v() const { return input_range_v_per_v * excitation_v; }
  // One ADC step in volts (the range spans 2·full_scale over 2^bits codes).
  double lsb_v() const;
};

// Units in which a gauge's signal can be reported.
enum class SignalUnit { kVolts, kStrain, kCurvature };
const char* SignalUnitName(SignalUnit unit);  // "volts", "strain", "curvature"
bool ParseSignalUnit(std::string_view word, SignalUnit* unit);

double StrainToVoltage(double strain, const BridgeConfig& bridge);
double VoltageToStrain(double volts, const BridgeConfig& bridge);
double StrainToCurvature(double strain, const BridgeConfig& bridge);  // 1/m
double CurvatureToStrain(double curvature, const BridgeConfig& bridge);
// A bridge voltage in the asked unit.
double VoltageToSignal(double volts, SignalUnit unit, const BridgeConfig& bridge);

// True when a reading is at (or beyond) the ADC's rail: an open gauge or a broken lead drives the
// quarter bridge to saturation. Within 1 % of full scale counts.
bool AtRail(double volts, const BridgeConfig& bridge);

}  // namespace facecast::capture::strain
