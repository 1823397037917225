#include "common/csv.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>

#include "common/error.h"
#include "common/file_io.h"

namespace safed {
namespace {

std::string Where(const std::string& source, std::size_t line, std::size_t column) {
  return source + ":" + std::to_string(line) + ":" + std::to_string(column);
}

std::string Quote(std::string_view field) {
  constexpr std::size_t kMaxShown = 40;
  std::string shown(field.substr(0, kMaxShown));
  if (field.size() > kMaxShown) shown += "...";
  return "'" + shown + "'";
}

// Splits a line (without its terminator) into fields at commas.
void SplitFields(std::string_view line, std::vector<std::string_view>* fields) {
  fields->clear();
  std::size_t start = 0;
  while (true) {
    std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      fields->push_back(line.substr(start));
      return;
    }
    fields->push_back(line.substr(start, comma - start));
    start = comma + 1;
  }
}

// Refuses an empty text, or one with a NUL byte (located by its line and column).
void CheckNotEmptyNoNul(std::string_view text, const std::string& source) {
  if (text.empty()) throw InputError("empty file (no header)", source);
  if (const void* nul = std::memchr(text.data(), '\0', text.size())) {
    const std::size_t offset = static_cast<const char*>(nul) - text.data();
    std::size_t line = 1, line_start = 0;
    for (std::size_t i = 0; i < offset; ++i) {
      if (text[i] == '\n') {
        ++line;
        line_start = i + 1;
      }
    }
    throw InputError("NUL byte in file", Where(source, line, offset - line_start + 1));
  }
}

// Reads `text` one line at a time, counting lines from 1.
struct LineReader {
  std::string_view text;
  std::size_t pos;
  std::size_t line_no;

  // Sets `*line` to the next line (without "\n" or "\r\n"); false at the end of the text.
  bool Next(std::string_view* line) {
    if (pos >= text.size()) return false;
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view l = text.substr(pos, end - pos);
    if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
    *line = l;
    pos = end + 1;
    ++line_no;
    return true;
  }
};

// Splits the header line into `*fields` and appends its (non-empty) column names to `*header`.
void ParseHeaderLine(std::string_view line, const std::string& source,
                     std::vector<std::string_view>* fields, std::vector<std::string>* header) {
  if (line.empty()) throw InputError("missing header (first line is empty)", Where(source, 1, 1));
  SplitFields(line, fields);
  bool all_numeric = true;
  for (std::string_view f : *fields) {
    double ignored;
    if (!ParseFiniteDouble(f, &ignored)) all_numeric = false;
  }
  if (all_numeric) {
    throw InputError("missing header (first line " + Quote(line) + " is numeric)",
                     Where(source, 1, 1));
  }
  std::size_t column = 1;
  for (std::size_t i = 0; i < fields->size(); ++i) {
    if ((*fields)[i].empty()) {
      throw InputError("empty column name in header (column " + std::to_string(i + 1) + ")",
                       Where(source, 1, column));
    }
    header->emplace_back((*fields)[i]);
    column += (*fields)[i].size() + 1;
  }
}

// Throws the error for a header that differs from `expected_header`, naming the first difference.
[[noreturn]] void ThrowWrongHeader(const std::vector<std::string>& header,
                                   const std::vector<std::string>& expected_header,
                                   const std::string& source) {
  std::string expected;
  for (const auto& name : expected_header) expected += (expected.empty() ? "" : ",") + name;
  std::size_t i = 0;
  std::size_t column = 1;
  while (i < header.size() && i < expected_header.size() && header[i] == expected_header[i]) {
    column += header[i].size() + 1;
    ++i;
  }
  std::string detail;
  if (i < header.size() && i < expected_header.size()) {
    detail = "column " + std::to_string(i + 1) + " is " + Quote(header[i]) + ", expected " +
             Quote(expected_header[i]);
  } else if (i < expected_header.size()) {
    detail = "missing column " + Quote(expected_header[i]);
  } else {
    detail = "unexpected extra column " + Quote(header[i]);
  }
  throw InputError("wrong header (" + detail + "; expected " + expected + ")",
                   Where(source, 1, column));
}

// Throws the error for row `line_no` (`line`, split into `fields`) not having `num_cols` fields.
[[noreturn]] void ThrowFieldCount(const std::vector<std::string_view>& fields, std::size_t num_cols,
                                  std::string_view line, const std::string& source,
                                  std::size_t line_no) {
  const bool short_row = fields.size() < num_cols;
  std::size_t col = 1;
  for (std::size_t i = 0; i < std::min(fields.size(), num_cols); ++i) {
    col += fields[i].size() + 1;
  }
  throw InputError(std::string(short_row ? "short row" : "extra field") + " (" +
                       std::to_string(fields.size()) + " fields, expected " +
                       std::to_string(num_cols) + ")",
                   Where(source, line_no, short_row ? line.size() + 1 : col));
}

// Appends the values of row `line_no` (split into `fields`, one per header column) to `*values`.
void AppendRowValues(const std::vector<std::string_view>& fields,
                     const std::vector<std::string>& header, const std::string& source,
                     std::size_t line_no, std::vector<double>* values) {
  const std::size_t num_cols = header.size();
  std::size_t col = 1;
  for (std::size_t i = 0; i < num_cols; ++i) {
    double value;
    if (!ParseFiniteDouble(fields[i], &value)) {
      double parsed;
      const char* first = fields[i].data();
      auto r = std::from_chars(first, first + fields[i].size(), parsed);
      const bool nonfinite = r.ec == std::errc() && r.ptr == first + fields[i].size();
      const bool out_of_range = r.ec == std::errc::result_out_of_range;
      const char* kind = nonfinite           ? "non-finite value "
                         : out_of_range      ? "value out of range "
                         : fields[i].empty() ? "empty field "
                                             : "non-numeric field ";
      throw InputError(
          kind + Quote(fields[i]) + " in column " + std::to_string(i + 1) + " (" + header[i] + ")",
          Where(source, line_no, col));
    }
    values->push_back(value);
    col += fields[i].size() + 1;
  }
}

}  // namespace

bool ParseFiniteDouble(std::string_view field, double* value) {
  if (field.empty()) return false;
  const char* first = field.data();
  const char* last = first + field.size();
  auto result = std::from_chars(first, last, *value, std::chars_format::general);
  return result.ec == std::errc() && result.ptr == last && std::isfinite(*value);
}

std::size_t CsvTable::ColumnIndex(const std::string& name, const std::string& source) const {
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i] == name) return i;
  }
  throw InputError("no column named '" + name + "' in the header", source + ":1");
}

CsvTable ParseCsv(std::string_view text, const std::string& source,
                  const std::vector<std::string>* expected_header) {
  CheckNotEmptyNoNul(text, source);

  CsvTable table;
  std::vector<std::string_view> fields;
  LineReader lines{text, 0, 0};

  std::string_view line;
  lines.Next(&line);
  ParseHeaderLine(line, source, &fields, &table.header);
  if (expected_header != nullptr && table.header != *expected_header) {
    ThrowWrongHeader(table.header, *expected_header, source);
  }

  const std::size_t num_cols = table.header.size();
  table.values.reserve(num_cols * (text.size() / (8 * num_cols) + 1));
  while (lines.Next(&line)) {
    if (line.empty()) {
      if (lines.pos >= text.size()) break;  // a final "\n" (or "\r\n") ends the file
      throw InputError("empty row", Where(source, lines.line_no, 1));
    }
    SplitFields(line, &fields);
    if (fields.size() != num_cols) ThrowFieldCount(fields, num_cols, line, source, lines.line_no);
    AppendRowValues(fields, table.header, source, lines.line_no, &table.values);
    ++table.num_rows;
  }
  return table;
}

CsvTable ReadCsv(const std::string& path, const std::vector<std::string>* expected_header) {
  return ParseCsv(ReadFileBytes(path), path, expected_header);
}

}  // namespace safed
