// The canonical CSV log: every bad-input case of the contract is an error that
// names file, line and column; a written log reads back bit for bit.

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "ratebench/log/csv_log.h"
#include "ratebench/testutil/testutil.h"

namespace ratebench::log {
namespace {

using ::testing::HasSubstr;

Result<Log> parse(const std::string& text) {
  Result<LogReader> r = LogReader::from_string("in.csv", text);
  if (!r) return r.error();
  Log log;
  log.header = r->header();
  for (;;) {
    Result<size_t> n = r->read(log.data, 3);  // small blocks: exercise block boundaries
    if (!n) return n.error();
    if (*n == 0) return log;
  }
}

std::string error_of(const std::string& text) {
  Result<Log> r = parse(text);
  if (r) return "(no error)";
  EXPECT_EQ(r.error().kind, ErrorKind::kBadInput);
  return r.error().message;
}

TEST(CsvLog, ReadsHeaderMetadataAndColumnsInAnyOrder) {
  const Result<Log> r = parse(
      "# recorded on bench 2\n"
      "# lat=47.92\n"
      "# imu = SN1234\n"
      "gz,t,ax,pos\n"
      "-5.4e-05,0.01,0.1,+z\r\n"
      "-5.5e-05,0.02,0.2,\n"
      "-5.6e-05,0.03,0.3,+z@90\n");
  ASSERT_TRUE(r) << r.error().message;
  const Log& log = *r;
  EXPECT_EQ(log.header.comments, std::vector<std::string>{"recorded on bench 2"});
  EXPECT_EQ(log.header.meta("lat"), "47.92");
  EXPECT_EQ(log.header.meta("imu"), "SN1234");
  EXPECT_TRUE(log.header.has(Column::gz));
  EXPECT_FALSE(log.header.has(Column::gx));
  ASSERT_EQ(log.data.rows(), 3u);
  EXPECT_DOUBLE_EQ(log.data[Column::t][2], 0.03);
  EXPECT_DOUBLE_EQ(log.data[Column::gz][0], -5.4e-05);
  EXPECT_EQ(log.data.pos_label(0), "+z");
  EXPECT_EQ(log.data.pos_label(1), "");
  EXPECT_EQ(log.data.pos_label(2), "+z@90");
}

TEST(CsvLog, LastLineWithoutNewlineIsRead) {
  const Result<Log> r = parse("t,ax\n1,2\n2,3");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->data.rows(), 2u);
}

TEST(CsvLog, UnknownColumnWarnsAndIsIgnored) {
  const Result<Log> r = parse("t,ax,humidity\n1,2,40\n2,3,41\n");
  ASSERT_TRUE(r) << r.error().message;
  ASSERT_EQ(r->header.warnings.size(), 1u);
  EXPECT_THAT(r->header.warnings[0], HasSubstr("in.csv:1:3: unknown column \"humidity\""));
  EXPECT_EQ(r->data.rows(), 2u);
}

TEST(CsvLog, MissingTimeColumnIsAnError) {
  EXPECT_THAT(error_of("gx,gy\n1,2\n"), HasSubstr("in.csv:1: missing required column t"));
}

TEST(CsvLog, MissingSensorColumnsIsAnError) {
  EXPECT_THAT(error_of("t,temp_c\n1,2\n"), HasSubstr("in.csv:1: no sensor column"));
}

TEST(CsvLog, NoHeaderIsAnError) {
  EXPECT_THAT(error_of("# only a comment\n"), HasSubstr("no header line"));
  EXPECT_THAT(error_of(""), HasSubstr("no header line"));
}

TEST(CsvLog, DuplicateColumnIsAnError) {
  EXPECT_THAT(error_of("t,gx,gx\n"), HasSubstr("in.csv:1:3 (gx): column gx appears twice"));
}

TEST(CsvLog, TooFewFieldsNamesTheLine) {
  EXPECT_THAT(error_of("t,gx,gy\n1,2,3\n2,3\n"), HasSubstr("in.csv:3:2 (gx): too few fields: 2 of 3"));
}

TEST(CsvLog, TooManyFieldsNamesTheLine) {
  EXPECT_THAT(error_of("t,gx\n1,2\n2,3,4\n"), HasSubstr("in.csv:3:3: too many fields"));
}

TEST(CsvLog, NonNumericValueNamesLineAndColumn) {
  EXPECT_THAT(error_of("# c\nt,gx,gy\n1,2,3\n2,x3,4\n"), HasSubstr("in.csv:4:2 (gx): non-numeric value \"x3\""));
  EXPECT_THAT(error_of("t,gx\n1,2.0.1\n"), HasSubstr("in.csv:2:2 (gx): non-numeric value \"2.0.1\""));
}

TEST(CsvLog, EmptyValueIsAnError) {
  EXPECT_THAT(error_of("t,gx,gy\n1,,3\n"), HasSubstr("in.csv:2:2 (gx): empty value"));
}

TEST(CsvLog, NanAndInfinityAreErrors) {
  EXPECT_THAT(error_of("t,gx\n1,nan\n"), HasSubstr("in.csv:2:2 (gx): NaN or infinity \"nan\""));
  EXPECT_THAT(error_of("t,gx\n1,2\n2,-inf\n"), HasSubstr("in.csv:3:2 (gx): NaN or infinity \"-inf\""));
  EXPECT_THAT(error_of("t,gx\n1,1e999\n"), HasSubstr("in.csv:2:2 (gx)"));
}

TEST(CsvLog, TimeThatDoesNotIncreaseIsAnError) {
  EXPECT_THAT(error_of("gx,t\n1,0.1\n1,0.2\n1,0.2\n"), HasSubstr("in.csv:4:2 (t): time does not increase"));
  EXPECT_THAT(error_of("t,gx\n5,1\n4,1\n"), HasSubstr("in.csv:3:1 (t): time does not increase (4 after 5)"));
}

TEST(CsvLog, BlankLineInsideDataIsAnErrorButTrailingBlankLinesAreNot) {
  EXPECT_THAT(error_of("t,gx\n1,2\n\n2,3\n"), HasSubstr("in.csv:3: blank line inside the data"));
  const Result<Log> r = parse("t,gx\n1,2\n2,3\n\n\n");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->data.rows(), 2u);
}

TEST(CsvLog, CommentAfterHeaderIsAnError) {
  EXPECT_THAT(error_of("t,gx\n1,2\n# late\n"), HasSubstr("in.csv:3: comment line after the header"));
}

TEST(CsvLog, RowsBeforeAnErrorAreKept) {
  Result<LogReader> r = LogReader::from_string("in.csv", "t,gx\n1,2\n2,3\n3,oops\n");
  ASSERT_TRUE(r);
  LogData data;
  Result<size_t> n = r->read(data, 100);
  ASSERT_FALSE(n);
  EXPECT_EQ(data.rows(), 2u);
  EXPECT_EQ(data[Column::gx].size(), 2u);
}

// A file large enough to be read in two halves at once gives what one pass
// gives: the same rows, and the same message (its line counted from the
// file's start) for an error in the second half, a blank line anywhere, or a
// time step back exactly at the first line of the second half.
TEST(CsvLog, TwoHalvesReadAsOnePass) {
  testutil::TempDir dir;
  const std::string head = "# big\nt,gx,gy\n";
  std::string body;
  std::vector<size_t> line_start;  // byte offset of each data line in the file
  const size_t rows = 1'800'000;   // about 40 MB: above the 32 MB split threshold
  char buf[64];
  for (size_t i = 0; i < rows; ++i) {
    line_start.push_back(head.size() + body.size());
    const int len = std::snprintf(buf, sizeof buf, "%zu.0025,%zu,-%zu.5\n", i, i % 977, i % 131);
    body.append(buf, static_cast<size_t>(len));
  }
  const auto write = [&](const std::string& name, const std::string& b) {
    const std::string path = dir.file(name);
    std::FILE* f = std::fopen(path.c_str(), "wb");
    std::fwrite(head.data(), 1, head.size(), f);
    std::fwrite(b.data(), 1, b.size(), f);
    std::fclose(f);
    return path;
  };
  {
    const Result<Log> r = read_log(write("ok.csv", body));
    ASSERT_TRUE(r) << r.error().message;
    ASSERT_EQ(r->data.rows(), rows);
    for (size_t i : {size_t{0}, rows / 2 - 1, rows / 2, rows / 2 + 1, rows - 1}) {
      EXPECT_EQ(r->data[Column::t][i], static_cast<double>(i) + 0.0025) << i;
      EXPECT_EQ(r->data[Column::gx][i], static_cast<double>(i % 977)) << i;
      EXPECT_EQ(r->data[Column::gy][i], -static_cast<double>(i % 131) - 0.5) << i;
    }
  }
  const auto line_of = [&](size_t row) { return std::to_string(row + 3); };  // comment and header first
  const auto with_line = [&](size_t row, const std::string& text) {
    std::string b = body;
    const size_t at = line_start[row] - head.size(), end = b.find('\n', at);
    b.replace(at, end - at, text);
    return b;
  };
  {  // an error in the second half names its line in the file
    const size_t row = rows * 3 / 4;
    const Result<Log> r = read_log(write("bad.csv", with_line(row, std::to_string(row) + ".0025,1,oops")));
    ASSERT_FALSE(r);
    EXPECT_THAT(r.error().message, HasSubstr("bad.csv:" + line_of(row) + ":3 (gy): non-numeric value"));
  }
  {  // the line where the second half starts (the same rule as the reader's) steps back in time
    const uint64_t size = head.size() + body.size(), mid = head.size() + (size - head.size()) / 2;
    size_t row = 0;
    while (line_start[row] < mid) ++row;  // the first line start after the middle
    if (line_start[row] == mid) ++row;    // the split is after the newline that follows the middle
    // Its time, earlier and of the same length, so that the file and its middle stay where they were.
    const std::string t = std::to_string(row) + ".0025";
    const std::string line = body.substr(line_start[row] - head.size(), body.find('\n', line_start[row] - head.size()) -
                                                                            (line_start[row] - head.size()));
    const Result<Log> r =
        read_log(write("join.csv", with_line(row, "0." + std::string(t.size() - 2, '5') + line.substr(t.size()))));
    ASSERT_FALSE(r);
    EXPECT_THAT(r.error().message, HasSubstr("join.csv:" + line_of(row) + ":1 (t): time does not increase"));
  }
  {  // a blank line in the first half
    const size_t row = rows / 4;
    const Result<Log> r = read_log(write("blank.csv", with_line(row, "")));
    ASSERT_FALSE(r);
    EXPECT_THAT(r.error().message, HasSubstr("blank.csv:" + line_of(row) + ": blank line inside the data"));
  }
}

TEST(CsvLog, MissingFileIsAnError) {
  Result<Log> r = read_log("/nonexistent/dir/log.csv");
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error().message, HasSubstr("/nonexistent/dir/log.csv: cannot open"));
}

TEST(CsvLog, RoundTripIsExactThroughAFile) {
  testutil::TempDir dir;
  Log log;
  log.header.comments = {"round trip"};
  log.header.set_meta("lat", "-33.5");
  log.header.set_meta("imu", "SN9");
  for (Column c : {Column::t, Column::gx, Column::gy, Column::gz, Column::ax, Column::ay, Column::az, Column::table_deg,
                   Column::level_x_deg, Column::level_y_deg, Column::temp_c, Column::pos}) {
    log.header.present |= bit(c);
  }
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  // Enough rows to cross the reader's and the writer's 1 MiB chunk boundaries.
  const size_t rows = 40000;
  double t = 1000.0;
  const char* labels[] = {"+x", "", "rot:z:-360", "+z@90"};
  for (size_t i = 0; i < rows; ++i) {
    t += 0.0025 + 1e-7 * std::abs(n(rng));
    log.data[Column::t].push_back(t);
    for (int c = 1; c < kNumNumericColumns; ++c)
      log.data.values[static_cast<size_t>(c)].push_back(n(rng) * std::pow(10.0, c - 6));
    log.data.pos.push_back(log.data.intern_label(labels[(i / 1000) % 4]));
  }
  log.data[Column::gx][5] = 5e-324;  // a denormal survives too
  log.data[Column::gy][6] = -0.0;
  const std::string path = dir.file("log.csv");
  ASSERT_TRUE(write_log(path, log));

  Result<Log> back = read_log(path);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->header.comments, log.header.comments);
  EXPECT_EQ(back->header.metadata, log.header.metadata);
  EXPECT_EQ(back->header.present, log.header.present);
  ASSERT_EQ(back->data.rows(), rows);
  for (int c = 0; c < kNumNumericColumns; ++c) {
    const auto& a = log.data.values[static_cast<size_t>(c)];
    const auto& b = back->data.values[static_cast<size_t>(c)];
    for (size_t i = 0; i < rows; ++i) {
      ASSERT_EQ(std::memcmp(&a[i], &b[i], sizeof(double)), 0) << "column " << c << " row " << i;
    }
  }
  for (size_t i = 0; i < rows; ++i) ASSERT_EQ(back->data.pos_label(i), log.data.pos_label(i)) << i;
}

TEST(CsvLog, ImuSamplesFillAbsentChannelsWithZero) {
  Result<Log> r = parse("t,gz,ax\n1,0.5,9.8\n");
  ASSERT_TRUE(r);
  const auto s = imu_samples(*r);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0].omega_b_radps, Eigen::Vector3d(0, 0, 0.5));
  EXPECT_EQ(s[0].f_b_mps2, Eigen::Vector3d(9.8, 0, 0));
}

}  // namespace
}  // namespace ratebench::log
