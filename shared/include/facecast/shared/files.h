// Whole-file reads and atomic writes. Every file Facecast writes (models, calibrations, recordings,
// keys, plots) goes through WriteFileAtomically, so a crash or a full disk never leaves a half file
// where a good one was: the bytes go to a temporary file in the same folder, are flushed and
// fsynced, then renamed over the target, and the folder is fsynced.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "facecast/shared/status.h"

namespace facecast {

Result<std::string> ReadFile(const std::filesystem::path& path);

// `mode` is the permission of the new file (0600 for secrets).
Status WriteFileAtomically(const std::filesystem::path& path, std::string_view contents,
                           std::uint32_t mode = 0644);

}  // namespace facecast
