// The test vectors in shared/PROTOCOL.md, checked byte for byte through the facecast-frame tool
// that the document tells other implementers to use.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <vector>

#include "facecast/shared/channels.h"

namespace {

std::string Output(const std::string& command) {
  std::string out;
  FILE* pipe = popen(command.c_str(), "r");
  if (!pipe) return out;
  std::array<char, 512> chunk;
  while (std::fgets(chunk.data(), chunk.size(), pipe)) out += chunk.data();
  pclose(pipe);
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

struct Vector {
  std::string frame;
  std::string hex;
};

std::vector<Vector> ReadVectors(const std::filesystem::path& document) {
  std::ifstream in(document);
  std::vector<Vector> vectors;
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("frame: ", 0) == 0) vectors.push_back({line.substr(7), ""});
    if (line.rfind("hex: ", 0) == 0 && !vectors.empty()) vectors.back().hex = line.substr(5);
  }
  return vectors;
}

TEST(ProtocolVectors, EveryDocumentedVectorEncodesAndDecodesExactly) {
  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  const char* bin = std::getenv("FACECAST_BIN_DIR");
  ASSERT_TRUE(source && bin) << "run through ctest";
  std::vector<Vector> vectors = ReadVectors(std::filesystem::path(source) / "shared/PROTOCOL.md");
  ASSERT_GE(vectors.size(), 3u) << "PROTOCOL.md lost its frame test vectors";
  std::string tool = std::string(bin) + "/facecast-frame";
  for (const Vector& v : vectors) {
    ASSERT_FALSE(v.hex.empty()) << v.frame;
    EXPECT_EQ(Output(tool + " encode " + v.frame), v.hex) << v.frame;
    // Decoding gives words that encode to the same bytes again.
    std::string words = Output(tool + " decode " + v.hex);
    ASSERT_FALSE(words.empty()) << v.hex;
    EXPECT_EQ(Output(tool + " encode " + words), v.hex) << words;
  }
  EXPECT_NE(std::system((tool + " decode 0d01 2>/dev/null").c_str()), 0) << "truncated is rejected";
}

// The frame section lists the 28 channels with their indices and bit ranges: exactly kChannels.
TEST(ProtocolVectors, TheDocumentedChannelTableIsTheSchema) {
  const char* source = std::getenv("FACECAST_SOURCE_DIR");
  ASSERT_TRUE(source) << "run through ctest";
  std::ifstream in(std::filesystem::path(source) / "shared/PROTOCOL.md");
  const std::regex row(R"(^\| (\d+) \| `(\w+)` \| (upper|lower) \| (\d+)–(\d+) \|$)");
  std::vector<std::string> names;
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (!std::regex_match(line, m, row)) continue;
    const int index = std::stoi(m[1]);
    ASSERT_EQ(index, static_cast<int>(names.size())) << line;
    ASSERT_LT(index, facecast::kChannelCount) << line;
    const facecast::ChannelInfo& c = facecast::kChannels[static_cast<std::size_t>(index)];
    EXPECT_EQ(m[2].str(), c.name) << line;
    EXPECT_EQ(m[3].str(), c.region == facecast::Region::kUpperFace ? "upper" : "lower") << line;
    EXPECT_EQ(std::stoi(m[4]), 10 * index) << line;
    EXPECT_EQ(std::stoi(m[5]), 10 * index + 9) << line;
    names.push_back(m[2]);
  }
  EXPECT_EQ(names.size(), static_cast<std::size_t>(facecast::kChannelCount));
}

}  // namespace
