#include "processing/io/csv.h"

#include <gtest/gtest.h>

#include "processing/io/input_error.h"

namespace swimcap::processing {
namespace {

const std::vector<std::string> kColumns = {"name", "x"};

TEST(Csv, HeaderCommentsBlankLinesCrLfAndSpaces) {
  const CsvTable t = ParseCsv("# points\r\nName , X\r\n\r\n  a , 1.5 \r\nb,\t-2e-3\n", "p.csv", kColumns);
  ASSERT_EQ(t.records.size(), 2u);
  EXPECT_EQ(t.records[0].line, 4);
  EXPECT_EQ(t.Text(t.records[0], 0), "a");
  EXPECT_DOUBLE_EQ(t.Number(t.records[0], 1), 1.5);
  EXPECT_DOUBLE_EQ(t.Number(t.records[1], 1), -2e-3);
}

TEST(Csv, HeaderOnlyFirstRecordAndNotWhenItIsData) {
  // A data line that happens to come first is data, not a header.
  const CsvTable t = ParseCsv("a,1\nname,x\n", "p.csv", kColumns);
  ASSERT_EQ(t.records.size(), 2u);
  EXPECT_THROW(t.Number(t.records[1], 1), InputError);
}

TEST(Csv, ErrorsNameFileLineAndColumn) {
  try {
    ParseCsv("a,1\nb,1,2\n", "p.csv", kColumns);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "p.csv");
    EXPECT_EQ(e.field(), "line 2");
    EXPECT_STREQ(e.what(), "p.csv: line 2: expected 2 fields (name,x), got 3: 'b,1,2'");
  }
  const CsvTable t = ParseCsv("a,1x\nb,\nc,1e999\n", "p.csv", kColumns);
  try {
    t.Number(t.records[0], 1);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "p.csv: line 1: column 'x': expected a number, got '1x'");
  }
  EXPECT_THROW(t.Number(t.records[1], 1), InputError);
  EXPECT_THROW(t.Number(t.records[2], 1), InputError);  // out of range
  EXPECT_THROW(ParseCsv(std::string_view("a,\0", 3), "p.csv", kColumns), InputError);
}

TEST(Csv, BinaryGarbageNeverCrashes) {
  std::string junk;
  for (int i = 0; i < 4096; ++i) junk += static_cast<char>((i * 7919) % 256);
  try {
    const CsvTable t = ParseCsv(junk, "junk", kColumns);
    for (const CsvRecord& r : t.records) (void)t.Text(r, 0);
  } catch (const InputError&) {
  }
}

TEST(Csv, MissingFileIsNamed) {
  try {
    ReadCsvFile("/nonexistent/x.csv", kColumns);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/x.csv: cannot open file for reading");
  }
}

TEST(Csv, HeaderNamesTheColumns) {
  const CsvTable t = ParseCsvWithHeader("# poses\n\n frame , segment,x\r\n3,torso,0.5\n", "p.csv");
  ASSERT_EQ(t.columns, (std::vector<std::string>{"frame", "segment", "x"}));
  ASSERT_EQ(t.records.size(), 1u);
  EXPECT_EQ(t.records[0].line, 4);
  EXPECT_EQ(t.Text(t.records[0], 1), "torso");
  EXPECT_EQ(CsvColumnIndex(t, {"time", "FRAME"}), 0);
  EXPECT_EQ(CsvColumnIndex(t, {"y"}), -1);
  EXPECT_THROW(ParseCsvWithHeader("a,b\n1,2,3\n", "p.csv"), InputError);
  try {
    ParseCsvWithHeader("# only a comment\n\n", "e.csv");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "e.csv: no header line (empty file?)");
  }
  EXPECT_THROW(ReadCsvFileWithHeader("/nonexistent/x.csv"), InputError);
}

}  // namespace
}  // namespace swimcap::processing
