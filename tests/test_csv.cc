// The strict CSV reader: good input, and every bad-input path with its location.
#include <gtest/gtest.h>

#include <string>

#include "common/csv.h"
#include "common/error.h"

namespace safed {
namespace {

const std::vector<std::string> kHeader = {"x0", "u0", "xdot0"};

// Parses and expects an InputError whose problem contains `what` and location is `where`.
void ExpectError(const std::string& text, const std::string& what, const std::string& where,
                 const std::vector<std::string>* header = &kHeader) {
  try {
    ParseCsv(text, "d.csv", header);
    FAIL() << "no error for input: " << text;
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find(what), std::string::npos) << e.what();
    EXPECT_EQ(e.location(), where) << e.what();
  }
}

TEST(Csv, ParsesGoodTable) {
  const CsvTable table = ParseCsv("x0,u0,xdot0\n1,2,3\n-4.5,1e-3,7.25E2\n", "d.csv", &kHeader);
  ASSERT_EQ(table.num_rows, 2u);
  ASSERT_EQ(table.num_cols(), 3u);
  EXPECT_EQ(table.at(0, 0), 1.0);
  EXPECT_EQ(table.at(1, 0), -4.5);
  EXPECT_EQ(table.at(1, 1), 1e-3);
  EXPECT_EQ(table.at(1, 2), 725.0);
  EXPECT_EQ(table.ColumnIndex("xdot0", "d.csv"), 2u);
  EXPECT_THROW(table.ColumnIndex("y", "d.csv"), InputError);
}

TEST(Csv, AcceptsCrlfAndMissingFinalNewline) {
  const CsvTable table = ParseCsv("x0,u0,xdot0\r\n1,2,3\r\n4,5,6", "d.csv", &kHeader);
  ASSERT_EQ(table.num_rows, 2u);
  EXPECT_EQ(table.at(1, 2), 6.0);
}

TEST(Csv, HeaderOnlyIsAnEmptyTable) {
  EXPECT_EQ(ParseCsv("x0,u0,xdot0\n", "d.csv", &kHeader).num_rows, 0u);
}

TEST(Csv, RoundTripsShortestDecimals) {
  const double v = 0.1 + 0.2;  // 0.30000000000000004
  const CsvTable table = ParseCsv(
      "x0,u0,xdot0\n0.30000000000000004,5e-324,1.7976931348623157e308\n", "d.csv", &kHeader);
  EXPECT_EQ(table.at(0, 0), v);
  EXPECT_EQ(table.at(0, 1), 5e-324);
  EXPECT_EQ(table.at(0, 2), 1.7976931348623157e308);
}

TEST(Csv, EmptyFile) { ExpectError("", "empty file", "d.csv"); }

TEST(Csv, MissingHeader) { ExpectError("1,2,3\n4,5,6\n", "missing header", "d.csv:1:1"); }

TEST(Csv, EmptyFirstLine) { ExpectError("\n1,2,3\n", "missing header", "d.csv:1:1"); }

TEST(Csv, WrongHeaderNamesTheColumn) {
  ExpectError("x0,u1,xdot0\n1,2,3\n", "column 2 is 'u1', expected 'u0'", "d.csv:1:4");
}

TEST(Csv, HeaderMissingColumn) {
  ExpectError("x0,u0\n1,2\n", "missing column 'xdot0'", "d.csv:1:7");
}

TEST(Csv, HeaderExtraColumn) {
  ExpectError("x0,u0,xdot0,z\n1,2,3,4\n", "unexpected extra column 'z'", "d.csv:1:13");
}

TEST(Csv, EmptyColumnName) { ExpectError("x0,,xdot0\n", "empty column name", "d.csv:1:4"); }

TEST(Csv, ShortRow) {
  ExpectError("x0,u0,xdot0\n1,2,3\n4,5\n", "short row (2 fields", "d.csv:3:4");
}

TEST(Csv, ExtraField) {
  ExpectError("x0,u0,xdot0\n1,2,3,9\n", "extra field (4 fields, expected 3)", "d.csv:2:7");
}

TEST(Csv, NonNumericField) {
  ExpectError("x0,u0,xdot0\n1,2,3\n1,abc,3\n", "non-numeric field 'abc' in column 2 (u0)",
              "d.csv:3:3");
}

TEST(Csv, PartlyNumericField) {
  ExpectError("x0,u0,xdot0\n1,2.5x,3\n", "non-numeric field '2.5x'", "d.csv:2:3");
}

TEST(Csv, SpacesAreNotNumbers) {
  ExpectError("x0,u0,xdot0\n1, 2,3\n", "non-numeric field ' 2'", "d.csv:2:3");
}

TEST(Csv, EmptyField) { ExpectError("x0,u0,xdot0\n1,,3\n", "empty field", "d.csv:2:3"); }

TEST(Csv, NaN) {
  ExpectError("x0,u0,xdot0\n1,2,nan\n", "non-finite value 'nan' in column 3 (xdot0)", "d.csv:2:5");
  ExpectError("x0,u0,xdot0\nNaN,2,3\n", "non-finite value 'NaN'", "d.csv:2:1");
}

TEST(Csv, Infinity) {
  ExpectError("x0,u0,xdot0\n1,inf,3\n", "non-finite value 'inf'", "d.csv:2:3");
  ExpectError("x0,u0,xdot0\n1,-Infinity,3\n", "non-finite value '-Infinity'", "d.csv:2:3");
}

TEST(Csv, Overflow) { ExpectError("x0,u0,xdot0\n1,1e999,3\n", "out of range", "d.csv:2:3"); }

TEST(Csv, NulByte) {
  ExpectError(std::string("x0,u0,xdot0\n1,2", 15) + std::string(1, '\0') + "3\n", "NUL byte",
              "d.csv:2:4");
}

TEST(Csv, EmptyRowInTheMiddle) {
  ExpectError("x0,u0,xdot0\n1,2,3\n\n4,5,6\n", "empty row", "d.csv:3:1");
}

TEST(Csv, MissingFile) {
  try {
    ReadCsv("/nonexistent/dir/data.csv", &kHeader);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.problem().find("cannot read file"), std::string::npos);
    EXPECT_EQ(e.location(), "/nonexistent/dir/data.csv");
  }
}

}  // namespace
}  // namespace safed
