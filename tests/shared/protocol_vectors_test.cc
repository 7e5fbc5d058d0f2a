// The test vectors in shared/PROTOCOL.md, checked byte for byte through the facecast-frame tool
// that the document tells other implementers to use.
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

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

}  // namespace
