#include "facecast/shared/flags.h"

#include <gtest/gtest.h>

#include <vector>

#include "facecast/shared/log.h"

namespace facecast {
namespace {

std::optional<int> ParseWords(FlagParser& flags, std::vector<std::string> words) {
  std::vector<char*> argv;
  for (auto& w : words) argv.push_back(w.data());
  return flags.Parse(static_cast<int>(argv.size()), argv.data());
}

TEST(Flags, ParsesEveryKindAndReportsErrors) {
  std::string key;
  std::int64_t port = 7;
  double rate = 0;
  bool verbose = false;
  std::vector<std::string> avatars;
  FlagParser flags("tool", "[options]", "A tool.");
  flags.AddString("key", &key, "FILE", "key file", FlagParser::kRequired);
  flags.AddInt("port", &port, "N", "port");
  flags.AddDouble("rate", &rate, "HZ", "rate");
  flags.AddBool("verbose", &verbose, "talk");
  flags.AddStringList("avatar", &avatars, "FILE", "avatars");
  EXPECT_EQ(ParseWords(flags, {"tool", "--key", "k", "--port=9", "--rate", "2.5", "--verbose",
                               "--avatar", "a.glb", "b.glb", "--avatar", "c.glb"}),
            std::nullopt);
  EXPECT_EQ(key, "k");
  EXPECT_EQ(port, 9);
  EXPECT_DOUBLE_EQ(rate, 2.5);
  EXPECT_TRUE(verbose);
  EXPECT_EQ(avatars, (std::vector<std::string>{"a.glb", "b.glb", "c.glb"}));
  EXPECT_TRUE(flags.Given("port"));
  EXPECT_NE(flags.Help().find("--key FILE"), std::string::npos);
}

TEST(Flags, BadInputExitsTwoAndHelpExitsZero) {
  std::string key;
  std::int64_t port = 0;
  auto make = [&] {
    FlagParser flags("tool", "", "");
    flags.AddString("key", &key, "FILE", "key", FlagParser::kRequired);
    flags.AddInt("port", &port, "N", "port");
    return flags;
  };
  {
    auto f = make();
    EXPECT_EQ(ParseWords(f, {"tool", "--help"}), 0);
  }
  {
    auto f = make();
    EXPECT_EQ(ParseWords(f, {"tool"}), 2);
  }
  {
    auto f = make();
    EXPECT_EQ(ParseWords(f, {"tool", "--key"}), 2);
  }
  {
    auto f = make();
    EXPECT_EQ(ParseWords(f, {"tool", "--key", "k", "--port", "x9"}), 2);
  }
  {
    auto f = make();
    EXPECT_EQ(ParseWords(f, {"tool", "--key", "k", "--nope"}), 2);
  }
  {
    auto f = make();
    EXPECT_EQ(ParseWords(f, {"tool", "--key", "k", "--key", "j"}), 2);
  }
  {
    auto f = make();
    EXPECT_EQ(ParseWords(f, {"tool", "stray"}), 2);
  }
}

// --log-level: the word is checked, stored and applied only once the whole line parsed; a bad word
// exits 2 naming the flag and the five words; not giving it leaves the process's level alone.
TEST(Flags, LogLevelIsCheckedStoredAndApplied) {
  const LogLevel before = GetLogLevel();
  {
    LogLevel level = LogLevel::kInfo;
    FlagParser flags("tool", "[options]", "A tool.");
    flags.AddLogLevel(&level);
    SetLogLevel(LogLevel::kInfo);
    EXPECT_EQ(ParseWords(flags, {"tool", "--log-level", "warning"}), std::nullopt);
    EXPECT_EQ(level, LogLevel::kWarning);
    EXPECT_EQ(GetLogLevel(), LogLevel::kWarning);
    EXPECT_TRUE(flags.Given("log-level"));
    EXPECT_NE(flags.Help().find("--log-level LEVEL"), std::string::npos);
  }
  {
    FlagParser flags("tool", "[options]", "A tool.");
    flags.AddLogLevel();
    SetLogLevel(LogLevel::kError);
    EXPECT_EQ(ParseWords(flags, {"tool"}), std::nullopt);
    EXPECT_EQ(GetLogLevel(), LogLevel::kError);  // Not given: untouched.
    EXPECT_EQ(ParseWords(flags, {"tool", "--log-level=debug"}), std::nullopt);
    EXPECT_EQ(GetLogLevel(), LogLevel::kDebug);
  }
  {
    // A later bad flag fails the whole line: the level is not applied half-way.
    LogLevel level = LogLevel::kInfo;
    FlagParser flags("tool", "[options]", "A tool.");
    flags.AddLogLevel(&level);
    SetLogLevel(LogLevel::kInfo);
    testing::internal::CaptureStderr();
    EXPECT_EQ(ParseWords(flags, {"tool", "--log-level", "off", "--nope"}), 2);
    testing::internal::GetCapturedStderr();
    EXPECT_EQ(GetLogLevel(), LogLevel::kInfo);
  }
  {
    LogLevel level = LogLevel::kInfo;
    FlagParser flags("facecast-viewer", "[options]", "A tool.");
    flags.AddLogLevel(&level);
    testing::internal::CaptureStderr();
    EXPECT_EQ(ParseWords(flags, {"facecast-viewer", "--log-level", "loud"}), 2);
    EXPECT_EQ(testing::internal::GetCapturedStderr(),
              "facecast-viewer: --log-level: expected debug, info, warning, error or off (see "
              "--help)\n");
    EXPECT_EQ(level, LogLevel::kInfo);
  }
  SetLogLevel(before);
}

}  // namespace
}  // namespace facecast
