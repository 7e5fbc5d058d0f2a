#include "facecast/shared/flags.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <utility>

#include "facecast/shared/log.h"

namespace facecast {

FlagParser::FlagParser(std::string program, std::string usage, std::string description)
    : program_(std::move(program)),
      usage_(std::move(usage)),
      description_(std::move(description)) {}

void FlagParser::AddString(std::string name, std::string* out, std::string value_name,
                           std::string help, Requirement requirement) {
  flags_.push_back({std::move(name), std::move(value_name), std::move(help),
                    requirement == kRequired, false, false,
                    [out](const std::string& v, std::string*) {
                      *out = v;
                      return true;
                    }});
}

void FlagParser::AddStringList(std::string name, std::vector<std::string>* out,
                               std::string value_name, std::string help) {
  flags_.push_back({std::move(name), std::move(value_name), std::move(help), false, true, false,
                    [out](const std::string& v, std::string*) {
                      out->push_back(v);
                      return true;
                    }});
}

void FlagParser::AddInt(std::string name, std::int64_t* out, std::string value_name,
                        std::string help, Requirement requirement) {
  flags_.push_back({std::move(name), std::move(value_name), std::move(help),
                    requirement == kRequired, false, false,
                    [out](const std::string& v, std::string* why) {
                      std::int64_t value = 0;
                      auto [end, error] = std::from_chars(v.data(), v.data() + v.size(), value);
                      if (v.empty() || error != std::errc() || end != v.data() + v.size()) {
                        *why = "expected a whole number, got '" + v + "'";
                        return false;
                      }
                      *out = value;
                      return true;
                    }});
}

void FlagParser::AddDouble(std::string name, double* out, std::string value_name, std::string help,
                           Requirement requirement) {
  flags_.push_back({std::move(name), std::move(value_name), std::move(help),
                    requirement == kRequired, false, false,
                    [out](const std::string& v, std::string* why) {
                      double value = 0;
                      auto [end, error] = std::from_chars(v.data(), v.data() + v.size(), value);
                      if (v.empty() || error != std::errc() || end != v.data() + v.size() ||
                          !std::isfinite(value)) {
                        *why = "expected a number, got '" + v + "'";
                        return false;
                      }
                      *out = value;
                      return true;
                    }});
}

void FlagParser::AddBool(std::string name, bool* out, std::string help) {
  flags_.push_back({std::move(name), "", std::move(help), false, false, false,
                    [out](const std::string&, std::string*) {
                      *out = true;
                      return true;
                    }});
}

void FlagParser::AddLogLevel(LogLevel* out) {
  flags_.push_back({"log-level", "LEVEL", "debug, info, warning, error or off (default info)",
                    false, false, false, [this, out](const std::string& v, std::string* why) {
                      LogLevel level;
                      if (!ParseLogLevel(v, &level)) {
                        *why = "expected debug, info, warning, error or off";
                        return false;
                      }
                      log_level_ = level;
                      if (out) *out = level;
                      return true;
                    }});
}

FlagParser::Flag* FlagParser::Find(const std::string& name) {
  for (Flag& flag : flags_) {
    if (flag.name == name) return &flag;
  }
  return nullptr;
}

bool FlagParser::Given(const std::string& name) const {
  for (const Flag& flag : flags_) {
    if (flag.name == name) return flag.given;
  }
  return false;
}

std::optional<int> FlagParser::Parse(int argc, char** argv, int first) {
  auto fail = [this](const std::string& reason) {
    std::fprintf(stderr, "%s: %s (see --help)\n", program_.c_str(), reason.c_str());
    return 2;
  };
  for (int i = first; i < argc; ++i) {
    std::string word = argv[i];
    if (word == "--help" || word == "-h") {
      std::fputs(Help().c_str(), stdout);
      return 0;
    }
    if (word.rfind("--", 0) != 0) return fail("unexpected argument '" + word + "'");
    std::string name = word.substr(2);
    std::optional<std::string> inline_value;
    if (auto eq = name.find('='); eq != std::string::npos) {
      inline_value = name.substr(eq + 1);
      name.resize(eq);
    }
    Flag* flag = Find(name);
    if (!flag) return fail("unknown flag --" + name);
    if (flag->given && !flag->repeatable) return fail("--" + name + " given twice");
    flag->given = true;
    std::string why;
    if (flag->value_name.empty()) {
      if (inline_value) return fail("--" + name + " takes no value");
      flag->set("", &why);
      continue;
    }
    if (inline_value) {
      if (!flag->set(*inline_value, &why)) return fail("--" + name + ": " + why);
      continue;
    }
    if (i + 1 >= argc) return fail("--" + name + " needs a value " + flag->value_name);
    int taken = 0;
    while (i + 1 < argc && (taken == 0 || flag->repeatable) &&
           std::string(argv[i + 1]).rfind("--", 0) != 0) {
      if (!flag->set(argv[++i], &why)) return fail("--" + name + ": " + why);
      ++taken;
    }
    if (taken == 0) return fail("--" + name + " needs a value " + flag->value_name);
  }
  for (const Flag& flag : flags_) {
    if (flag.required && !flag.given) return fail("missing required flag --" + flag.name);
  }
  if (log_level_) SetLogLevel(*log_level_);
  return std::nullopt;
}

std::string FlagParser::Help() const {
  std::string text = "Usage: " + program_ + " " + usage_ + "\n\n" + description_ + "\n\nOptions:\n";
  for (const Flag& flag : flags_) {
    std::string left = "  --" + flag.name + (flag.value_name.empty() ? "" : " " + flag.value_name);
    if (left.size() < 30)
      left.resize(30, ' ');
    else
      left += "\n" + std::string(30, ' ');
    text += left + flag.help + (flag.required ? " (required)" : "") + "\n";
  }
  text += "  --help                      show this help and exit\n";
  return text;
}

}  // namespace facecast
