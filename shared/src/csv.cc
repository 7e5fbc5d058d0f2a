#include "facecast/shared/csv.h"

#include <charconv>
#include <cmath>
#include <cstdio>

#include "facecast/shared/files.h"

namespace facecast {
namespace {

// Splits one CSV record starting at `pos`; advances `pos` past its line end and counts the lines it
// spans (a quoted cell may hold a newline).
Status SplitRecord(std::string_view text, std::size_t* pos, int* line, const std::string& source,
                   std::vector<std::string>* cells) {
  cells->clear();
  std::string cell;
  bool quoted = false;
  int start_line = *line;
  std::size_t i = *pos;
  for (; i < text.size(); ++i) {
    char c = text[i];
    if (quoted) {
      if (c == '"') {
        if (i + 1 < text.size() && text[i + 1] == '"') {
          cell.push_back('"');
          ++i;
        } else {
          quoted = false;
        }
      } else {
        if (c == '\n') ++*line;
        cell.push_back(c);
      }
      continue;
    }
    if (c == '"' && cell.empty()) {
      quoted = true;
    } else if (c == ',') {
      cells->push_back(std::move(cell));
      cell.clear();
    } else if (c == '\n') {
      break;
    } else if (c != '\r') {
      cell.push_back(c);
    }
  }
  if (quoted) {
    return Status::Error(source + ":" + std::to_string(start_line) +
                         ": a quoted cell is not closed before the end of the file");
  }
  cells->push_back(std::move(cell));
  *pos = i + 1;
  ++*line;
  return Status::Ok();
}

bool IsBlank(const std::vector<std::string>& cells) {
  return cells.size() == 1 && cells[0].find_first_not_of(" \t") == std::string::npos;
}

}  // namespace

Result<CsvTable> CsvTable::Parse(std::string_view text, std::string source, Options options) {
  CsvTable table;
  table.source_ = std::move(source);
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  std::size_t pos = 0;
  int line = 1;
  std::vector<std::string> cells;
  while (pos < text.size() && table.header_.empty()) {
    int here = line;
    FACECAST_RETURN_IF_ERROR(SplitRecord(text, &pos, &line, table.source_, &cells));
    if (IsBlank(cells)) continue;
    for (auto& name : cells) {
      std::size_t b = name.find_first_not_of(" \t");
      std::size_t e = name.find_last_not_of(" \t");
      name = b == std::string::npos ? std::string() : name.substr(b, e - b + 1);
    }
    for (std::size_t i = 0; i < cells.size(); ++i) {
      for (std::size_t j = 0; j < i; ++j) {
        if (cells[i] == cells[j]) {
          return Status::Error(table.source_ + ":" + std::to_string(here) + ": column '" +
                               cells[i] + "' appears twice in the header");
        }
      }
    }
    table.header_ = cells;
  }
  if (table.header_.empty()) return Status::Error(table.source_ + ": no header row (empty file)");
  while (pos < text.size()) {
    int here = line;
    FACECAST_RETURN_IF_ERROR(SplitRecord(text, &pos, &line, table.source_, &cells));
    if (IsBlank(cells)) continue;
    std::size_t real_cells = cells.size();
    if (options.allow_short_rows && cells.size() < table.header_.size()) {
      cells.resize(table.header_.size());
    }
    if (cells.size() != table.header_.size()) {
      return Status::Error(table.source_ + ":" + std::to_string(here) + ": expected " +
                           std::to_string(table.header_.size()) + " cells as in the header, got " +
                           std::to_string(cells.size()));
    }
    table.rows_.push_back(cells);
    table.lines_.push_back(here);
    table.cell_counts_.push_back(real_cells);
  }
  return table;
}

Result<CsvTable> CsvTable::Load(const std::filesystem::path& path, Options options) {
  Result<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  return Parse(*text, path.string(), options);
}

std::optional<std::size_t> CsvTable::Column(std::string_view name) const {
  for (std::size_t i = 0; i < header_.size(); ++i) {
    if (header_[i] == name) return i;
  }
  return std::nullopt;
}

std::string CsvTable::Where(std::size_t row, std::size_t column) const {
  return source_ + ":" + std::to_string(lines_[row]) + ": column '" + header_[column] + "'";
}

Status CsvTable::MissingColumn(std::string_view name) const {
  return Status::Error(source_ + ":1: missing required column '" + std::string(name) + "'");
}

Result<double> CsvTable::Number(std::size_t row, std::size_t column) const {
  std::string_view cell = rows_[row][column];
  while (!cell.empty() && (cell.front() == ' ' || cell.front() == '\t')) cell.remove_prefix(1);
  while (!cell.empty() && (cell.back() == ' ' || cell.back() == '\t')) cell.remove_suffix(1);
  if (!cell.empty() && cell.front() == '+') cell.remove_prefix(1);
  double value = 0;
  auto [end, error] = std::from_chars(cell.data(), cell.data() + cell.size(), value);
  if (cell.empty() || error != std::errc() || end != cell.data() + cell.size()) {
    return Status::Error(Where(row, column) + ": expected a number, got '" + rows_[row][column] +
                         "'");
  }
  if (!std::isfinite(value)) {
    return Status::Error(Where(row, column) + ": expected a finite number, got '" +
                         rows_[row][column] + "'");
  }
  return value;
}

CsvWriter::CsvWriter(const std::vector<std::string>& header) : columns_(header.size()) {
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (i) text_.push_back(',');
    text_ += header[i];
  }
  text_.push_back('\n');
}

void CsvWriter::AddRow(const double* values, std::size_t count) {
  FACECAST_CHECK(count == columns_);
  char number[32];
  for (std::size_t i = 0; i < count; ++i) {
    if (i) text_.push_back(',');
    int n = std::snprintf(number, sizeof number, "%.9g", values[i]);
    text_.append(number, static_cast<std::size_t>(n));
  }
  text_.push_back('\n');
}

Status CsvWriter::Save(const std::filesystem::path& path) const {
  return WriteFileAtomically(path, text_);
}

}  // namespace facecast
