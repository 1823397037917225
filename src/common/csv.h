// A strict, fast CSV reader for numeric tables (the dataset format of
// docs/formats.md).
//
// Rules: the first line is a header of column names; every following line is a row with
// exactly as many comma-separated fields as the header; every field is a complete decimal
// number (std::from_chars, no surrounding spaces, no leading '+') and finite. Lines end in
// "\n" (a "\r" before it is accepted); the last line may lack it; empty lines are errors.
// A NUL byte anywhere is an error. Each error is an InputError whose location is
// "<source>:<line>:<character column>" and whose message names the field and its column.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace safed {

struct CsvTable {
  std::vector<std::string> header;
  std::size_t num_rows = 0;
  std::vector<double> values;  // row-major, num_rows * header.size()

  std::size_t num_cols() const { return header.size(); }
  double at(std::size_t row, std::size_t col) const { return values[row * header.size() + col]; }
  // Index of a column by name; throws InputError naming `source` when absent.
  std::size_t ColumnIndex(const std::string& name, const std::string& source) const;
};

// Parses `text`. If `expected_header` is non-null the header must equal it exactly.
// `source` names the input in error messages (a path, or "<stdin>").
CsvTable ParseCsv(std::string_view text, const std::string& source,
                  const std::vector<std::string>* expected_header = nullptr);

// Reads and parses a file (see ParseCsv).
CsvTable ReadCsv(const std::string& path,
                 const std::vector<std::string>* expected_header = nullptr);

// Parses one whole field as a finite double; false if it is not one.
bool ParseFiniteDouble(std::string_view field, double* value);

}  // namespace safed
