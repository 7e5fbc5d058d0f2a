// What the development sweep tools (tests/capture_face/*_sweep.cc) share: their list arguments and
// where the reference assets are. Each prints its own figures.
#pragma once

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "facecast/shared/flags.h"

namespace facecast::capture::face::sweep_tool {

// "a,b,,c" -> {"a", "b", "c"}.
inline std::vector<std::string> Split(const std::string& text, char separator) {
  std::vector<std::string> out;
  for (std::size_t a = 0; a <= text.size();) {
    const std::size_t b = std::min(text.find(separator, a), text.size());
    if (b > a) out.push_back(text.substr(a, b - a));
    a = b + 1;
  }
  return out;
}

// --seeds LIST as whole numbers; false (the item named on stderr) when one is not.
inline bool ParseSeeds(const char* tool, const std::string& list, std::vector<std::uint64_t>* out) {
  out->clear();
  for (const std::string& s : Split(list, ',')) {
    std::uint64_t seed = 0;
    const auto [ptr, e] = std::from_chars(s.data(), s.data() + s.size(), seed);
    if (e != std::errc() || ptr != s.data() + s.size()) {
      std::fprintf(stderr, "%s: --seeds: '%s' is not a whole number (see --help)\n", tool,
                   s.c_str());
      return false;
    }
    out->push_back(seed);
  }
  return true;
}

// --assets DIR, which FindAssets reads.
inline void AddAssetsFlag(FlagParser* flags, std::string* assets) {
  flags->AddString("assets", assets, "DIR",
                   "the reference assets (default $FACECAST_ASSETS_REF, else the build's "
                   "../shared/assets-ref)");
}

// The assets folder: --assets, else $FACECAST_ASSETS_REF, else the build's default; exported as
// FACECAST_ASSETS_REF, where the tests' AssetsRef() looks. False (after saying so: the tool then
// exits 0, as a test skips) when the folder is absent.
inline bool FindAssets(const char* tool, const char* build_default, std::string* assets) {
  if (assets->empty()) {
    const char* env = std::getenv("FACECAST_ASSETS_REF");
    *assets = env != nullptr ? env : build_default;
  }
  std::error_code ec;
  if (!std::filesystem::is_directory(*assets, ec)) {
    std::fprintf(stderr,
                 "%s: skipped: the reference assets folder %s is absent (give --assets DIR or "
                 "FACECAST_ASSETS_REF)\n",
                 tool, assets->c_str());
    return false;
  }
  setenv("FACECAST_ASSETS_REF", assets->c_str(), 1);
  return true;
}

}  // namespace facecast::capture::face::sweep_tool
