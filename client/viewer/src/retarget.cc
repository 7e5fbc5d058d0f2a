#include "facecast/viewer/retarget.h"

#include <algorithm>
#include <cmath>
#include <glm/gtc/quaternion.hpp>
#include <nlohmann/json.hpp>

#include "facecast/shared/files.h"

namespace facecast::viewer {
namespace {

// The eye sources are ARKit names outside the 28-channel schema (the headset does not see the
// eyes).
constexpr std::array<std::string_view, kEyeSourceCount> kEyeSourceNames = {
    "eyeBlinkLeft",     "eyeBlinkRight", "eyeLookUpLeft",  "eyeLookUpRight", "eyeLookDownLeft",
    "eyeLookDownRight", "eyeLookInLeft", "eyeLookInRight", "eyeLookOutLeft", "eyeLookOutRight",
};

using Json = nlohmann::json;

Status EntryError(const std::string& source, const std::string& target, const std::string& what) {
  // `target` is the entry's label: "target 'Smile'" or "expression 'aa'".
  return Status::Error(source + ": " + target + ": " + what);
}

Result<float> Number(const Json& value, const std::string& source, const std::string& target,
                     const std::string& field) {
  if (!value.is_number())
    return EntryError(source, target, "'" + field + "' must be a number, got " + value.dump());
  const double v = value.get<double>();
  if (!std::isfinite(v)) return EntryError(source, target, "'" + field + "' must be finite");
  return static_cast<float>(v);
}

Status ParseCurve(const Json& value, const std::string& source, const std::string& target,
                  Curve* curve) {
  if (value.is_string()) {
    const std::string name = value.get<std::string>();
    if (name == "linear")
      curve->kind = Curve::Kind::kLinear;
    else if (name == "smoothstep")
      curve->kind = Curve::Kind::kSmoothstep;
    else
      return EntryError(source, target,
                        "'curve' must be \"linear\", \"smoothstep\", {\"gamma\": g} or "
                        "{\"points\": [[x, y], ...]}, got \"" +
                            name + "\"");
    return Status::Ok();
  }
  if (!value.is_object() || value.size() != 1) {
    return EntryError(source, target,
                      "'curve' must be \"linear\", \"smoothstep\", {\"gamma\": g} or {\"points\": "
                      "[[x, y], ...]}");
  }
  if (value.contains("gamma")) {
    Result<float> gamma = Number(value["gamma"], source, target, "curve.gamma");
    if (!gamma.ok()) return gamma.status();
    if (*gamma <= 0.0f) return EntryError(source, target, "'curve.gamma' must be > 0");
    curve->kind = Curve::Kind::kGamma;
    curve->gamma = *gamma;
    return Status::Ok();
  }
  if (value.contains("points")) {
    const Json& points = value["points"];
    if (!points.is_array() || points.size() < 2 || points.size() > Curve::kMaxPoints) {
      return EntryError(source, target,
                        "'curve.points' must be an array of 2 to " +
                            std::to_string(Curve::kMaxPoints) + " [x, y] pairs");
    }
    curve->kind = Curve::Kind::kPoints;
    curve->point_count = 0;
    for (const Json& point : points) {
      if (!point.is_array() || point.size() != 2 || !point[0].is_number() ||
          !point[1].is_number()) {
        return EntryError(
            source, target,
            "'curve.points' entries must be [x, y] number pairs, got " + point.dump());
      }
      auto& p = curve->points[static_cast<std::size_t>(curve->point_count++)];
      p = {point[0].get<float>(), point[1].get<float>()};
      if (curve->point_count > 1 &&
          p[0] <= curve->points[static_cast<std::size_t>(curve->point_count - 2)][0]) {
        return EntryError(source, target, "'curve.points' x values must increase");
      }
    }
    return Status::Ok();
  }
  return EntryError(source, target, "'curve' object must have 'gamma' or 'points'");
}

Result<MappingEntry> ParseEntry(const std::string& entry_name, const Json& value,
                                const std::string& source, const std::string& kind) {
  MappingEntry entry;
  entry.target = entry_name;
  const std::string target = kind + " '" + entry_name + "'";
  if (!value.is_object()) return EntryError(source, target, "must be an object with 'from'");
  for (const auto& [key, field] : value.items()) {
    if (key == "from") {
      if (!field.is_object() || field.empty()) {
        return EntryError(source, target,
                          "'from' must be a non-empty object {\"channelName\": weight, ...}");
      }
      for (const auto& [name, weight] : field.items()) {
        const std::optional<int> found = FindSource(name);
        if (!found) {
          return EntryError(source, target,
                            "'from': '" + name +
                                "' is not a channel of shared/channels.h nor an eye source "
                                "(eyeBlinkLeft, eyeLookUpLeft, ...)");
        }
        Result<float> w = Number(weight, source, target, "from." + name);
        if (!w.ok()) return w.status();
        entry.terms.push_back({*found, *w});
      }
    } else if (key == "gain") {
      Result<float> gain = Number(field, source, target, "gain");
      if (!gain.ok()) return gain.status();
      entry.gain = *gain;
    } else if (key == "clamp") {
      if (!field.is_array() || field.size() != 2 || !field[0].is_number() ||
          !field[1].is_number()) {
        return EntryError(source, target, "'clamp' must be [min, max]");
      }
      entry.clamp_min = field[0].get<float>();
      entry.clamp_max = field[1].get<float>();
      if (!(entry.clamp_min <= entry.clamp_max))
        return EntryError(source, target, "'clamp' min must not exceed max");
    } else if (key == "curve") {
      FACECAST_RETURN_IF_ERROR(ParseCurve(field, source, target, &entry.curve));
    } else {
      return EntryError(source, target,
                        "unknown field '" + key + "' (expected from, gain, clamp, curve)");
    }
  }
  if (entry.terms.empty()) return EntryError(source, target, "has no 'from'");
  return entry;
}

// The default VRM preset rules (client/viewer/README.md, "VRM"): the vowels as the bridge's vmc-out
// sends them, the blinks and gaze from the eye sources, the emotions from the shapes that carry
// them.
constexpr DefaultVrmRule kDefaultVrmRules[] = {
    {"aa", {"jawOpen"}, {1.0f}},
    {"ih", {"mouthStretchLeft", "mouthStretchRight"}, {0.5f, 0.5f}},
    {"ou", {"mouthPucker"}, {1.0f}},
    {"ee",
     {"mouthUpperUpLeft", "mouthUpperUpRight", "mouthLowerDownLeft", "mouthLowerDownRight"},
     {0.25f, 0.25f, 0.25f, 0.25f}},
    {"oh", {"mouthFunnel"}, {1.0f}},
    {"blink", {"eyeBlinkLeft", "eyeBlinkRight"}, {0.5f, 0.5f}},
    {"blinkLeft", {"eyeBlinkLeft"}, {1.0f}},
    {"blinkRight", {"eyeBlinkRight"}, {1.0f}},
    {"lookUp", {"eyeLookUpLeft", "eyeLookUpRight"}, {0.5f, 0.5f}},
    {"lookDown", {"eyeLookDownLeft", "eyeLookDownRight"}, {0.5f, 0.5f}},
    {"lookLeft", {"eyeLookOutLeft", "eyeLookInRight"}, {0.5f, 0.5f}},
    {"lookRight", {"eyeLookInLeft", "eyeLookOutRight"}, {0.5f, 0.5f}},
    {"happy", {"mouthSmileLeft", "mouthSmileRight"}, {0.5f, 0.5f}},
    {"angry", {"browDownLeft", "browDownRight"}, {0.5f, 0.5f}},
    {"sad", {"mouthFrownLeft", "mouthFrownRight", "browInnerUp"}, {0.25f, 0.25f, 0.5f}},
    {"relaxed", {"cheekSquintLeft", "cheekSquintRight"}, {0.5f, 0.5f}},
    {"surprised", {"browOuterUpLeft", "browOuterUpRight"}, {0.5f, 0.5f}},
};

// The rule an expression gets: the mapping file's entry for it, else (when automatic) the default
// table's for a preset, or {its ARKit source: 1} for a perfect-sync custom expression.
const MappingEntry* FindExpressionEntry(const MappingSpec* spec, const gltf::VrmExpression& e,
                                        std::vector<bool>* matched) {
  if (!spec) return nullptr;
  for (std::size_t i = 0; i < spec->expressions.size(); ++i) {
    const std::string& key = spec->expressions[i].target;
    const bool same = e.preset ? gltf::VrmPresetName(key) == e.name : key == e.name;
    if (!same) continue;
    (*matched)[i] = true;
    return &spec->expressions[i];
  }
  return nullptr;
}

}  // namespace

std::span<const DefaultVrmRule> DefaultVrmRules() { return kDefaultVrmRules; }

void VrmEyeRotations(const AvatarAsset& asset, const std::array<float, kSourceCount>& sources,
                     glm::quat* left, glm::quat* right) {
  *left = *right = glm::quat(1.0f, 0.0f, 0.0f, 0.0f);
  const gltf::Vrm& vrm = asset.vrm;
  if (!vrm.look_at.bones || (vrm.left_eye < 0 && vrm.right_eye < 0)) return;
  auto eye = [&](int offset) {
    return sources[static_cast<std::size_t>(kFirstEyeSource) + static_cast<std::size_t>(offset)];
  };
  const gltf::VrmLookAt& range = vrm.look_at;
  // Yaw towards the avatar's left (+x when it faces +z) about +y; pitch up. A 0.x model faces -z
  // in its own frame, where a turn about +x lifts the gaze instead of lowering it.
  const float up_sign = vrm.version == gltf::VrmVersion::kVrm0 ? 1.0f : -1.0f;
  auto turn = [&](float yaw_deg, float up_deg) {
    return glm::angleAxis(glm::radians(yaw_deg), glm::vec3(0.0f, 1.0f, 0.0f)) *
           glm::angleAxis(glm::radians(up_sign * up_deg), glm::vec3(1.0f, 0.0f, 0.0f));
  };
  const float left_up =
      eye(kEyeLookUpLeft) * range.vertical_up_deg - eye(kEyeLookDownLeft) * range.vertical_down_deg;
  const float right_up = eye(kEyeLookUpRight) * range.vertical_up_deg -
                         eye(kEyeLookDownRight) * range.vertical_down_deg;
  *left = turn(eye(kEyeLookOutLeft) * range.horizontal_outer_deg -
                   eye(kEyeLookInLeft) * range.horizontal_inner_deg,
               left_up);
  *right = turn(eye(kEyeLookInRight) * range.horizontal_inner_deg -
                    eye(kEyeLookOutRight) * range.horizontal_outer_deg,
                right_up);
}

std::string_view SourceName(int source) {
  FACECAST_CHECK(source >= 0 && source < kSourceCount);
  if (source < kChannelCount) return kChannels[static_cast<std::size_t>(source)].name;
  return kEyeSourceNames[static_cast<std::size_t>(source - kFirstEyeSource)];
}

std::optional<int> FindSource(std::string_view spelling) {
  if (std::optional<int> channel = FindChannel(spelling)) return channel;
  const std::optional<std::string_view> arkit = CanonicalArkitName(spelling);
  if (!arkit) return std::nullopt;
  for (int i = 0; i < kEyeSourceCount; ++i) {
    if (kEyeSourceNames[static_cast<std::size_t>(i)] == *arkit) return kFirstEyeSource + i;
  }
  return std::nullopt;
}

float Curve::Evaluate(float x) const {
  switch (kind) {
    case Kind::kLinear:
      return x;
    case Kind::kSmoothstep: {
      const float t = std::clamp(x, 0.0f, 1.0f);
      return t * t * (3.0f - 2.0f * t);
    }
    case Kind::kGamma:
      return std::copysign(std::pow(std::fabs(x), gamma), x);
    case Kind::kPoints: {
      if (point_count == 0) return x;
      if (x <= points[0][0]) return points[0][1];
      for (int i = 1; i < point_count; ++i) {
        const auto& a = points[static_cast<std::size_t>(i - 1)];
        const auto& b = points[static_cast<std::size_t>(i)];
        if (x <= b[0]) return a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0]);
      }
      return points[static_cast<std::size_t>(point_count - 1)][1];
    }
  }
  return x;
}

Result<MappingSpec> ParseMappingSpec(std::string_view text, const std::string& source) {
  Json json;
  try {
    json = Json::parse(text.begin(), text.end());
  } catch (const Json::parse_error& e) {
    // nlohmann's message carries "at line L, column C".
    return Status::Error(source + ": not valid JSON: " + e.what());
  }
  if (!json.is_object())
    return Status::Error(source + ": the mapping must be a JSON object {\"targets\": {...}}");
  MappingSpec spec;
  spec.source = source;
  for (const auto& [key, value] : json.items()) {
    if (key == "auto") {
      if (!value.is_boolean()) return Status::Error(source + ": 'auto' must be true or false");
      spec.automatic = value.get<bool>();
    } else if (key == "targets") {
      if (!value.is_object())
        return Status::Error(source + ": 'targets' must be an object keyed by morph-target name");
      for (const auto& [target, entry] : value.items()) {
        Result<MappingEntry> parsed = ParseEntry(target, entry, source, "target");
        if (!parsed.ok()) return parsed.status();
        spec.entries.push_back(std::move(parsed).value());
      }
    } else if (key == "expressions") {
      if (!value.is_object())
        return Status::Error(source +
                             ": 'expressions' must be an object keyed by VRM expression name");
      for (const auto& [name, entry] : value.items()) {
        Result<MappingEntry> parsed = ParseEntry(name, entry, source, "expression");
        if (!parsed.ok()) return parsed.status();
        spec.expressions.push_back(std::move(parsed).value());
      }
    } else if (key == "comment" || key == "$schema") {
      continue;
    } else {
      return Status::Error(source + ": unknown top-level field '" + key +
                           "' (expected auto, targets, expressions, comment)");
    }
  }
  return spec;
}

Result<MappingSpec> LoadMappingSpec(const std::filesystem::path& path) {
  Result<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseMappingSpec(*text, path.string());
}

RetargetMap RetargetMap::Build(const AvatarAsset& asset, const MappingSpec* spec) {
  RetargetMap map;
  map.defaults_.assign(static_cast<std::size_t>(asset.target_count), 0.0f);
  map.BuildExpressions(asset, spec);
  std::vector<bool> bound(static_cast<std::size_t>(asset.target_count), false);
  for (int t : map.bound_targets_) bound[static_cast<std::size_t>(t)] = true;
  std::vector<bool> matched_entry(spec ? spec->entries.size() : 0, false);
  for (const Mesh& mesh : asset.meshes) {
    for (std::size_t t = 0; t < mesh.target_names.size(); ++t) {
      const int target = mesh.first_target + static_cast<int>(t);
      map.defaults_[static_cast<std::size_t>(target)] = mesh.default_weights[t];
      const std::string& name = mesh.target_names[t];
      Rule rule;
      rule.target = target;
      rule.first_term = static_cast<int>(map.terms_.size());
      const MappingEntry* entry = nullptr;
      if (spec) {
        for (std::size_t e = 0; e < spec->entries.size(); ++e) {
          if (spec->entries[e].target != name) continue;
          entry = &spec->entries[e];
          matched_entry[e] = true;
          break;
        }
      }
      if (entry) {
        map.terms_.insert(map.terms_.end(), entry->terms.begin(), entry->terms.end());
        rule.gain = entry->gain;
        rule.clamp_min = entry->clamp_min;
        rule.clamp_max = entry->clamp_max;
        rule.curve = entry->curve;
      } else if ((!spec || spec->automatic) && !bound[static_cast<std::size_t>(target)]) {
        const std::optional<int> source = FindSource(name);
        if (!source) continue;
        map.terms_.push_back({*source, 1.0f});
      } else {
        continue;
      }
      rule.term_count = static_cast<int>(map.terms_.size()) - rule.first_term;
      map.rules_.push_back(rule);
    }
  }
  // The report.
  std::array<bool, kSourceCount> used{};
  std::vector<bool> driven(static_cast<std::size_t>(asset.target_count), false);
  for (const Rule& rule : map.rules_) {
    driven[static_cast<std::size_t>(rule.target)] = true;
    for (const MappingTerm& term : map.TermsOf(rule))
      used[static_cast<std::size_t>(term.source)] = true;
  }
  std::vector<bool> expression_driven(map.expressions_.size(), false);
  for (const Rule& rule : map.expression_rules_) {
    expression_driven[static_cast<std::size_t>(rule.target)] = true;
    for (const MappingTerm& term : map.TermsOf(rule))
      used[static_cast<std::size_t>(term.source)] = true;
  }
  for (const Bind& bind : map.binds_) {
    if (expression_driven[static_cast<std::size_t>(bind.expression)])
      driven[static_cast<std::size_t>(bind.target)] = true;
  }
  for (std::size_t e = 0; e < map.expressions_.size(); ++e) {
    if (!expression_driven[e]) map.report_.undriven_expressions.push_back(static_cast<int>(e));
  }
  map.report_.driven_expression_count = static_cast<int>(map.expression_rules_.size());
  for (int c = 0; c < kChannelCount; ++c) {
    if (!used[static_cast<std::size_t>(c)]) map.report_.idle_channels.push_back(c);
  }
  for (int s = kFirstEyeSource; s < kSourceCount; ++s)
    map.report_.uses_eye_sources |= used[static_cast<std::size_t>(s)];
  for (int t = 0; t < asset.target_count; ++t) {
    if (!driven[static_cast<std::size_t>(t)]) map.report_.undriven_targets.push_back(t);
  }
  map.report_.driven_target_count =
      static_cast<int>(std::count(driven.begin(), driven.end(), true));
  for (std::size_t e = 0; e < matched_entry.size(); ++e) {
    if (!matched_entry[e]) map.report_.unmatched_entries.push_back(spec->entries[e].target);
  }
  return map;
}

void RetargetMap::BuildExpressions(const AvatarAsset& asset, const MappingSpec* spec) {
  const gltf::Vrm& vrm = asset.vrm;
  if (!vrm.present()) return;
  std::size_t count = vrm.expressions.size();
  if (count > static_cast<std::size_t>(kMaxVrmExpressions)) {
    report_.warnings.push_back(std::to_string(count) + " VRM expressions: only the first " +
                               std::to_string(kMaxVrmExpressions) + " are driven");
    count = static_cast<std::size_t>(kMaxVrmExpressions);
  }
  report_.expression_count = static_cast<int>(count);
  // Perfect sync: custom expressions named after ARKit shapes we have a source for.
  for (std::size_t e = 0; e < count; ++e) {
    const gltf::VrmExpression& x = vrm.expressions[e];
    if (!x.preset && FindSource(x.name)) report_.perfect_sync = true;
  }
  const bool has_side_blinks =
      vrm.FindExpression("blinkLeft") >= 0 && vrm.FindExpression("blinkRight") >= 0;
  const bool automatic = !spec || spec->automatic;
  std::vector<bool> matched(spec ? spec->expressions.size() : 0, false);
  std::vector<bool> bound(static_cast<std::size_t>(asset.target_count), false);
  for (std::size_t e = 0; e < count; ++e) {
    const gltf::VrmExpression& x = vrm.expressions[e];
    Expression info;
    info.is_binary = x.is_binary;
    info.group = x.preset ? gltf::PresetGroup(x.name) : gltf::VrmPresetGroup::kOther;
    info.override_blink = x.override_blink;
    info.override_look_at = x.override_look_at;
    info.override_mouth = x.override_mouth;
    expressions_.push_back(info);
    for (const gltf::VrmMorphBind& b : x.binds) {
      const int target = asset.meshes[static_cast<std::size_t>(b.mesh)].first_target + b.target;
      binds_.push_back({static_cast<int>(e), target, b.weight});
      if (!bound[static_cast<std::size_t>(target)]) bound_targets_.push_back(target);
      bound[static_cast<std::size_t>(target)] = true;
    }
    Rule rule;
    rule.target = static_cast<int>(e);
    rule.first_term = static_cast<int>(terms_.size());
    if (const MappingEntry* entry = FindExpressionEntry(spec, x, &matched)) {
      terms_.insert(terms_.end(), entry->terms.begin(), entry->terms.end());
      rule.gain = entry->gain;
      rule.clamp_min = entry->clamp_min;
      rule.clamp_max = entry->clamp_max;
      rule.curve = entry->curve;
    } else if (automatic && !x.preset) {
      // Perfect sync: an ARKit-named custom expression follows its source one to one.
      const std::optional<int> source = FindSource(x.name);
      if (!source) continue;
      terms_.push_back({*source, 1.0f});
    } else if (automatic && !report_.perfect_sync) {
      if (x.name == "blink" && has_side_blinks) continue;  // blinkLeft/Right carry the blink.
      const auto* it =
          std::find_if(std::begin(kDefaultVrmRules), std::end(kDefaultVrmRules),
                       [&](const DefaultVrmRule& r) { return r.expression == x.name; });
      if (it == std::end(kDefaultVrmRules)) continue;
      for (std::size_t k = 0; k < it->sources.size() && !it->sources[k].empty(); ++k)
        terms_.push_back({*FindSource(it->sources[k]), it->weights[k]});
    } else {
      continue;
    }
    rule.term_count = static_cast<int>(terms_.size()) - rule.first_term;
    expression_rules_.push_back(rule);
  }
  for (std::size_t i = 0; i < matched.size(); ++i) {
    if (!matched[i]) report_.unmatched_expression_entries.push_back(spec->expressions[i].target);
  }
}

namespace {
float Evaluate(const RetargetMap::Rule& rule, std::span<const MappingTerm> terms,
               const SourceWeights& sources) {
  float sum = 0.0f;
  for (const MappingTerm& term : terms)
    sum += term.weight * sources[static_cast<std::size_t>(term.source)];
  return std::clamp(rule.curve.Evaluate(rule.gain * sum), rule.clamp_min, rule.clamp_max);
}
}  // namespace

void RetargetMap::ApplyExpressions(const SourceWeights& sources,
                                   std::span<float> expression_weights) const {
  FACECAST_CHECK(expression_weights.size() >= expressions_.size());
  std::fill(expression_weights.begin(), expression_weights.end(), 0.0f);
  for (const Rule& rule : expression_rules_)
    expression_weights[static_cast<std::size_t>(rule.target)] =
        Evaluate(rule, TermsOf(rule), sources);
  // VRM 1.0 (expressions.md, "Procedural override"): values are clamped to [0, 1] and isBinary
  // snaps them (an overriding expression overrides with its snapped value). Per group (mouth,
  // blink, look-at), an expression outside it that blocks it with a weight > 0 zeroes it; otherwise
  // those that blend it attenuate it by 1 - saturate(sum of their weights). An overridden isBinary
  // expression is zeroed by any effect > 0. Overrides of an expression's own group are ignored.
  constexpr int kGroups = 3;
  std::array<bool, kGroups> blocked{};
  std::array<float, kGroups> blend{};
  auto group_index = [](gltf::VrmPresetGroup g) {
    return g == gltf::VrmPresetGroup::kMouth    ? 0
           : g == gltf::VrmPresetGroup::kBlink  ? 1
           : g == gltf::VrmPresetGroup::kLookAt ? 2
                                                : -1;
  };
  for (std::size_t e = 0; e < expressions_.size(); ++e) {
    float& w = expression_weights[e];
    w = std::clamp(w, 0.0f, 1.0f);
    if (expressions_[e].is_binary) w = w > 0.5f ? 1.0f : 0.0f;
    if (w <= 0.0f) continue;
    const Expression& x = expressions_[e];
    const int own = group_index(x.group);
    const gltf::VrmOverride by_group[kGroups] = {x.override_mouth, x.override_blink,
                                                 x.override_look_at};
    for (int g = 0; g < kGroups; ++g) {
      if (g == own) continue;
      if (by_group[g] == gltf::VrmOverride::kBlock) blocked[static_cast<std::size_t>(g)] = true;
      if (by_group[g] == gltf::VrmOverride::kBlend) blend[static_cast<std::size_t>(g)] += w;
    }
  }
  for (std::size_t e = 0; e < expressions_.size(); ++e) {
    const int g = group_index(expressions_[e].group);
    if (g < 0) continue;
    const auto k = static_cast<std::size_t>(g);
    const float effect = blocked[k] ? 1.0f : std::min(blend[k], 1.0f);
    if (effect <= 0.0f) continue;
    float& w = expression_weights[e];
    w = expressions_[e].is_binary ? 0.0f : w * (1.0f - effect);
  }
}

void RetargetMap::Apply(const SourceWeights& sources, std::span<float> target_weights) const {
  FACECAST_CHECK(target_weights.size() == defaults_.size());
  std::copy(defaults_.begin(), defaults_.end(), target_weights.begin());
  if (!expressions_.empty()) {
    std::array<float, kMaxVrmExpressions> weights;
    ApplyExpressions(sources, std::span<float>(weights).first(expressions_.size()));
    for (int t : bound_targets_) target_weights[static_cast<std::size_t>(t)] = 0.0f;
    for (const Bind& bind : binds_)
      target_weights[static_cast<std::size_t>(bind.target)] +=
          weights[static_cast<std::size_t>(bind.expression)] * bind.weight;
    for (int t : bound_targets_) {
      float& w = target_weights[static_cast<std::size_t>(t)];
      w = std::clamp(w, 0.0f, 1.0f);
    }
  }
  for (const Rule& rule : rules_)
    target_weights[static_cast<std::size_t>(rule.target)] = Evaluate(rule, TermsOf(rule), sources);
}

const RetargetMap::Rule* RetargetMap::ExpressionRuleOf(int expression) const {
  for (const Rule& rule : expression_rules_) {
    if (rule.target == expression) return &rule;
  }
  return nullptr;
}

const RetargetMap::Rule* RetargetMap::RuleOf(int target) const {
  for (const Rule& rule : rules_) {
    if (rule.target == target) return &rule;
  }
  return nullptr;
}

std::string RetargetReport::ToString(const AvatarAsset& asset) const {
  std::string text = asset.source + ": " + std::to_string(driven_target_count) + " of " +
                     std::to_string(asset.target_count) + " morph targets driven";
  if (uses_eye_sources) text += " (some by the procedural eyes)";
  text += "\n  channels that drive nothing (" + std::to_string(idle_channels.size()) + "):";
  if (idle_channels.empty()) text += " none";
  for (int c : idle_channels) text.append(" ").append(kChannels[static_cast<std::size_t>(c)].name);
  text += "\n  targets nothing drives (" + std::to_string(undriven_targets.size()) + "):";
  if (undriven_targets.empty()) text += " none";
  for (int t : undriven_targets) text.append(" ").append(asset.TargetLabel(t));
  if (!unmatched_entries.empty()) {
    text += "\n  mapping entries whose target this avatar lacks:";
    for (const std::string& name : unmatched_entries) text.append(" ").append(name);
  }
  if (asset.vrm.present()) {
    text += "\n  " + std::string(gltf::VrmVersionName(asset.vrm.version)) + ": " +
            std::to_string(driven_expression_count) + " of " + std::to_string(expression_count) +
            " expressions driven" +
            (perfect_sync ? " (perfect sync: ARKit-named custom expressions one to one, presets "
                            "only by the map)"
                          : " (presets by the default VRM table)");
    text += "\n  expressions nothing drives (" + std::to_string(undriven_expressions.size()) + "):";
    if (undriven_expressions.empty()) text += " none";
    for (int e : undriven_expressions)
      text.append(" ").append(asset.vrm.expressions[static_cast<std::size_t>(e)].name);
  }
  if (!unmatched_expression_entries.empty()) {
    text += "\n  mapping expressions this avatar lacks:";
    for (const std::string& name : unmatched_expression_entries) text.append(" ").append(name);
  }
  for (const std::string& w : warnings) text += "\n  warning: " + w;
  return text;
}

}  // namespace facecast::viewer
