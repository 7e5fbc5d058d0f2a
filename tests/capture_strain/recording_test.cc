#include "facecast/capture/strain/recording.h"

#include <gtest/gtest.h>

#include <random>

namespace facecast::capture::strain {
namespace {

Result<Recording> Parse(const std::string& text) {
  auto table = CsvTable::Parse(text, "rec.csv");
  if (!table.ok()) return table.status();
  return ParseRecording(*table);
}

std::string Header(const std::string& drop = "") {
  std::string h = "t";
  for (int g = 0; g < kGaugeCount; ++g) {
    if (GaugeColumn(g) != drop) h.append(",").append(GaugeColumn(g));
  }
  return h;
}

TEST(Recording, RoundTripIsExact) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  Recording rec;
  for (int i = 0; i < 50; ++i) {
    rec.time_s.push_back(0.01 * i + 1e-13 * i * i);
    rec.volts.push_back(GaugeVector::NullaryExpr([&] { return 1e-3 * normal(rng); }));
    rec.lower.push_back(LowerVector::NullaryExpr([&] { return normal(rng); }));
    rec.face.push_back(FaceVector::NullaryExpr([&] { return normal(rng); }));
  }
  auto back = Parse(FormatRecording(rec));
  ASSERT_TRUE(back.ok()) << back.message();
  ASSERT_EQ(back->size(), rec.size());
  for (std::size_t i = 0; i < rec.size(); ++i) {
    EXPECT_EQ(back->time_s[i], rec.time_s[i]);
    EXPECT_EQ(back->volts[i], rec.volts[i]);
    EXPECT_EQ(back->lower[i], rec.lower[i]);
    EXPECT_EQ(back->face[i], rec.face[i]);
  }
  EXPECT_EQ(back->line[0], 2);
}

TEST(Recording, AnyColumnOrderAndUnknownColumnsIgnored) {
  auto rec = Parse("s7,note,s6,s5,s4,s3,s2,s1,s0,t\n7,hello,6,5,4,3,2,1,0,0.5\n");
  ASSERT_TRUE(rec.ok()) << rec.message();
  EXPECT_EQ(rec->time_s[0], 0.5);
  for (int g = 0; g < kGaugeCount; ++g) EXPECT_EQ(rec->volts[0](g), g);
  EXPECT_FALSE(rec->has_lower());
  EXPECT_FALSE(rec->has_face());
}

TEST(Recording, MissingRequiredColumnIsNamed) {
  auto rec = Parse(Header("s3") + "\n0,1,2,3,4,5,6,7\n");
  ASSERT_FALSE(rec.ok());
  EXPECT_NE(rec.message().find("rec.csv:1"), std::string::npos) << rec.message();
  EXPECT_NE(rec.message().find("'s3'"), std::string::npos) << rec.message();
  auto no_t = Parse("s0,s1,s2,s3,s4,s5,s6,s7\n0,1,2,3,4,5,6,7\n");
  ASSERT_FALSE(no_t.ok());
  EXPECT_NE(no_t.message().find("'t'"), std::string::npos) << no_t.message();
}

TEST(Recording, NonNumberAndNanNameLineAndColumn) {
  auto rec = Parse(Header() + "\n0,0,0,0,0,0,0,0,0\n0.01,0,0,x,0,0,0,0,0\n");
  ASSERT_FALSE(rec.ok());
  EXPECT_NE(rec.message().find("rec.csv:3"), std::string::npos) << rec.message();
  EXPECT_NE(rec.message().find("'s2'"), std::string::npos) << rec.message();
  auto nan = Parse(Header() + "\n0,0,0,0,0,0,0,nan,0\n");
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.message().find("rec.csv:2"), std::string::npos) << nan.message();
  EXPECT_NE(nan.message().find("'s6'"), std::string::npos) << nan.message();
}

TEST(Recording, TimeMustIncrease) {
  auto rec = Parse(Header() + "\n0.02,0,0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0,0,0\n");
  ASSERT_FALSE(rec.ok());
  EXPECT_NE(rec.message().find("rec.csv:3"), std::string::npos) << rec.message();
  EXPECT_NE(rec.message().find("increase"), std::string::npos) << rec.message();
}

TEST(Recording, IncompleteGroupIsAnError) {
  auto rec = Parse(Header() + ",b.jawOpen\n0,0,0,0,0,0,0,0,0,0.5\n");
  ASSERT_FALSE(rec.ok());
  EXPECT_NE(rec.message().find("b.mouthClose"), std::string::npos) << rec.message();
  EXPECT_NE(rec.message().find("1 of the 20"), std::string::npos) << rec.message();
}

}  // namespace
}  // namespace facecast::capture::strain
