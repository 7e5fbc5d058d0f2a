// CSV tables with a header row, as Facecast's recordings and curve files use them.
//
// Reading keeps every cell as text with its line number, so that the code that knows what a column
// means can parse it and, on failure, say "FILE:LINE: column 'NAME': expected a number, got 'x'".
// Accepts LF or CRLF line ends, a UTF-8 byte-order mark, blank lines (skipped) and quoted cells
// ("a,b" and "" escapes). A row with a different cell count from the header is an error.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "facecast/shared/status.h"

namespace facecast {

struct CsvOptions {
  // Accept rows with fewer cells than the header (Live Link Face writes `<timecode>,0` when
  // tracking is lost); they are padded with empty cells and CsvTable::CellCount() tells how many
  // were real.
  bool allow_short_rows = false;
};

class CsvTable {
 public:
  using Options = CsvOptions;

  // `source` names the text in error messages (usually the file path).
  static Result<CsvTable> Parse(std::string_view text, std::string source, Options options);
  static Result<CsvTable> Parse(std::string_view text, std::string source) {
    return Parse(text, std::move(source), Options{});
  }
  static Result<CsvTable> Load(const std::filesystem::path& path, Options options = Options{});

  const std::string& source() const { return source_; }
  const std::vector<std::string>& header() const { return header_; }
  std::size_t row_count() const { return rows_.size(); }
  std::size_t column_count() const { return header_.size(); }
  std::optional<std::size_t> Column(std::string_view name) const;
  const std::string& Cell(std::size_t row, std::size_t column) const { return rows_[row][column]; }
  int LineOf(std::size_t row) const { return lines_[row]; }  // 1-based line in the source.
  // Cells the row really had (== column_count() unless Options::allow_short_rows padded it).
  std::size_t CellCount(std::size_t row) const { return cell_counts_[row]; }

  // The cell as a finite double, or an error naming source, line and column. NaN and inf are
  // errors.
  Result<double> Number(std::size_t row, std::size_t column) const;
  // "SOURCE:LINE: column 'NAME': WHAT" for errors the caller finds in a cell.
  std::string Where(std::size_t row, std::size_t column) const;
  // Error for a required column that is absent.
  Status MissingColumn(std::string_view name) const;

 private:
  std::string source_;
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
  std::vector<int> lines_;
  std::vector<std::size_t> cell_counts_;
};

// Builds CSV text row by row; numbers are written with enough digits to round-trip a float (%.9g)
// or as asked.
class CsvWriter {
 public:
  explicit CsvWriter(const std::vector<std::string>& header);
  void AddRow(const double* values, std::size_t count);
  void AddRow(const std::vector<double>& values) { AddRow(values.data(), values.size()); }
  const std::string& text() const { return text_; }
  Status Save(const std::filesystem::path& path) const;  // Atomically.

 private:
  std::size_t columns_;
  std::string text_;
};

}  // namespace facecast
