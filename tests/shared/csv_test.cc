#include "facecast/shared/csv.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "facecast/shared/files.h"

namespace facecast {
namespace {

TEST(Csv, ParsesHeaderRowsQuotesAndLineEnds) {
  auto table =
      CsvTable::Parse("\xEF\xBB\xBFt, s0 ,name\r\n0.5,1e-3,\"a,\"\"b\"\"\"\r\n\n1,2,x\n", "mem");
  ASSERT_TRUE(table.ok()) << table.message();
  EXPECT_EQ(table->header(), (std::vector<std::string>{"t", "s0", "name"}));
  ASSERT_EQ(table->row_count(), 2u);
  EXPECT_EQ(table->Cell(0, 2), "a,\"b\"");
  EXPECT_EQ(table->LineOf(1), 4);
  EXPECT_DOUBLE_EQ(*table->Number(0, 1), 1e-3);
  EXPECT_EQ(table->Column("s0"), 1u);
  EXPECT_FALSE(table->Column("s1").has_value());
}

TEST(Csv, ErrorsNameSourceLineAndColumn) {
  auto table = CsvTable::Parse("t,s0\n0,1\n0.1,abc\n0.2,nan\n", "rec.csv");
  ASSERT_TRUE(table.ok());
  auto bad = table->Number(1, 1);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.message(), "rec.csv:3: column 's0': expected a number, got 'abc'");
  auto not_finite = table->Number(2, 1);
  ASSERT_FALSE(not_finite.ok());
  EXPECT_NE(not_finite.message().find("rec.csv:4: column 's0': expected a finite number"),
            std::string::npos);
  EXPECT_EQ(table->MissingColumn("s7").message(), "rec.csv:1: missing required column 's7'");
}

TEST(Csv, RejectsRaggedRowsUnlessAsked) {
  auto strict = CsvTable::Parse("a,b,c\n1,2,3\n4,0\n", "r.csv");
  ASSERT_FALSE(strict.ok());
  EXPECT_EQ(strict.message(), "r.csv:3: expected 3 cells as in the header, got 2");
  CsvTable::Options options;
  options.allow_short_rows = true;
  auto lenient = CsvTable::Parse("a,b,c\n1,2,3\n4,0\n", "r.csv", options);
  ASSERT_TRUE(lenient.ok());
  EXPECT_EQ(lenient->CellCount(1), 2u);
  EXPECT_EQ(lenient->Cell(1, 2), "");
  EXPECT_FALSE(CsvTable::Parse("a,a\n1,2\n", "d.csv").ok());
  EXPECT_FALSE(CsvTable::Parse("", "e.csv").ok());
  EXPECT_FALSE(CsvTable::Parse("a\n\"open\n", "q.csv").ok());
}

TEST(Csv, WriterRoundTripsThroughAFile) {
  std::filesystem::path dir = testing::TempDir();
  std::filesystem::path path = dir / "csv_writer_round_trip.csv";
  CsvWriter writer({"t", "x.jawOpen"});
  writer.AddRow({0.0, 0.123456789});
  writer.AddRow({1.0 / 3.0, 1.0});
  ASSERT_TRUE(writer.Save(path).ok());
  auto table = CsvTable::Load(path);
  ASSERT_TRUE(table.ok()) << table.message();
  ASSERT_EQ(table->row_count(), 2u);
  EXPECT_FLOAT_EQ(static_cast<float>(*table->Number(1, 0)), 1.0f / 3.0f);
  EXPECT_DOUBLE_EQ(*table->Number(0, 1), 0.123456789);
}

TEST(Files, AtomicWriteReplacesAndKeepsMode) {
  std::filesystem::path path = std::filesystem::path(testing::TempDir()) / "atomic_secret.key";
  ASSERT_TRUE(WriteFileAtomically(path, "first", 0600).ok());
  ASSERT_TRUE(WriteFileAtomically(path, "second", 0600).ok());
  EXPECT_EQ(*ReadFile(path), "second");
  auto perms = std::filesystem::status(path).permissions();
  EXPECT_EQ(perms & std::filesystem::perms::all,
            std::filesystem::perms::owner_read | std::filesystem::perms::owner_write);
  for (const auto& entry : std::filesystem::directory_iterator(path.parent_path())) {
    EXPECT_EQ(entry.path().filename().string().find(".atomic_secret.key.tmp"), std::string::npos)
        << "temporary left behind: " << entry.path();
  }
  auto missing = ReadFile("/nonexistent/dir/file");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.message().find("/nonexistent/dir/file"), std::string::npos);
  EXPECT_FALSE(WriteFileAtomically("/nonexistent/dir/file", "x").ok());
}

}  // namespace
}  // namespace facecast
