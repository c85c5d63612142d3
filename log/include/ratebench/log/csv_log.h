#pragma once
// The canonical CSV log (docs/contracts.md): the format every other
// tool reads and writes, so it is kept exactly.
//
//   # free-text comment            lines before the header starting with '#'
//   # key=value                    metadata, kept in order
//   t,gx,gy,gz,ax,ay,az,pos        header: names the columns, any order
//   0.0025,1e-5,...,+z             one sample per line
//
// `t` (s) is required, plus at least one of gx gy gz (rad/s, body) or
// ax ay az (specific force, m/s^2, body). Optional: table_deg, level_x_deg,
// level_y_deg, temp_c, pos (a label without commas; empty = transition).
// An unknown column is read past with a warning. Everything else that is off
// is an error naming file, line and column: a malformed line, a missing
// required column, a non-numeric value, NaN or infinity, a time that does not
// increase. Nothing is ever skipped silently.
//
// The reader streams: read() appends a bounded block of rows, so a log of any
// size is read in constant memory; read_log() reads a whole file.

#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "ratebench/core/result.h"
#include "ratebench/core/samples.h"

namespace ratebench::log {

enum class Column : uint8_t {
  t,
  gx,
  gy,
  gz,
  ax,
  ay,
  az,
  table_deg,
  level_x_deg,
  level_y_deg,
  temp_c,
  pos,  // the only text column
};
inline constexpr int kNumColumns = 12;
inline constexpr int kNumNumericColumns = 11;  // every column but pos

std::string_view column_name(Column c);
std::optional<Column> column_from_name(std::string_view name);
constexpr uint32_t bit(Column c) { return 1u << static_cast<unsigned>(c); }
inline constexpr uint32_t kGyroColumns = bit(Column::gx) | bit(Column::gy) | bit(Column::gz);
inline constexpr uint32_t kAccelColumns = bit(Column::ax) | bit(Column::ay) | bit(Column::az);

struct LogHeader {
  std::string source;                                         // file name, for messages
  std::vector<std::string> comments;                          // free-text comment lines
  std::vector<std::pair<std::string, std::string>> metadata;  // key=value, in file order
  std::vector<std::string> field_names;                       // header fields as written
  uint32_t present = 0;                                       // bit(Column) of each known column
  std::vector<std::string> warnings;                          // e.g. unknown columns

  bool has(Column c) const { return (present & bit(c)) != 0; }
  std::optional<std::string> meta(std::string_view key) const;
  void set_meta(std::string key, std::string value);  // replaces an existing key
};

// Column-major sample data: values[c] is filled for every present numeric
// column, and pos/pos_labels when the pos column is present.
struct LogData {
  std::array<std::vector<double>, kNumNumericColumns> values;
  std::vector<int32_t> pos;             // index into pos_labels, -1 = empty
  std::vector<std::string> pos_labels;  // distinct labels, first-seen order

  size_t rows() const { return values[0].size(); }
  const std::vector<double>& operator[](Column c) const { return values[static_cast<size_t>(c)]; }
  std::vector<double>& operator[](Column c) { return values[static_cast<size_t>(c)]; }
  std::string_view pos_label(size_t row) const;
  // Label index, adding the label on first use.
  int32_t intern_label(std::string_view label);
  void clear();
};

// Appends one IMU sample as a row of t, gx..gz, ax..az and temp_c.
void append_imu_sample(LogData& data, const ImuSample& s);

struct Log {
  LogHeader header;
  LogData data;
};

// IMU samples of a log; absent gyro or accelerometer channels read as zero.
std::vector<ImuSample> imu_samples(const Log& log);

class LogReader {
 public:
  static Result<LogReader> open_file(const std::string& path);
  // Parses text held in memory; `name` stands for the file in messages.
  static Result<LogReader> from_string(std::string name, std::string text);

  LogReader(LogReader&&) noexcept;
  LogReader& operator=(LogReader&&) noexcept;
  ~LogReader();

  const LogHeader& header() const { return header_; }
  // Appends up to max_rows rows to `out`; returns how many, 0 at end of file.
  // On error `out` keeps the rows before the bad line.
  Result<size_t> read(LogData& out, size_t max_rows);
  // 1-based number of the last line consumed.
  size_t line() const { return line_; }
  // Byte offset of the first input byte not yet consumed.
  uint64_t position() const { return file_read_ - (buffer_.size() - begin_); }

 private:
  friend Result<Log> read_log(const std::string& path);
  LogReader() = default;
  // A reader of the same file from byte `offset` (a line start) on, with
  // this one's header; its line numbers count from there.
  Result<LogReader> part_from(const std::string& path, uint64_t offset) const;
  Status parse_header();
  // Next line without its terminator; false at end of input.
  Result<bool> next_line(std::string_view& line);
  Status parse_row(std::string_view line, LogData& out);
  Error error_at(size_t field, std::string_view what) const;

  LogHeader header_;
  std::FILE* file_ = nullptr;
  std::string buffer_;
  size_t begin_ = 0;  // first unconsumed byte of buffer_
  bool eof_ = false;
  size_t line_ = 0;
  size_t blank_line_ = 0;          // a blank line seen, allowed only at the very end
  std::vector<int> field_column_;  // per field: Column, or -1 for an unknown one
  double last_t_s_ = 0.0;
  bool have_t_ = false;
  uint64_t file_read_ = 0;         // bytes read from the file so far
  uint64_t stop_at_ = UINT64_MAX;  // end of input at this byte (a part's end)
};

// The whole log. A large file is parsed in two halves at once (two cores);
// anything the halves cannot settle between them (an error anywhere, a blank
// line or a time step at the join) is read again in one pass, so the result
// and every message are those of the plain reader.
Result<Log> read_log(const std::string& path);

class LogWriter {
 public:
  // Writes comments, metadata and the header line naming `columns` in order.
  static Result<LogWriter> create(const std::string& path, const LogHeader& header, std::vector<Column> columns);

  LogWriter(LogWriter&&) noexcept;
  LogWriter& operator=(LogWriter&&) noexcept;
  ~LogWriter();

  // Appends rows [begin, end) of `data`; data must hold every column written.
  Status append(const LogData& data, size_t begin, size_t end);
  Status append(const LogData& data) { return append(data, 0, data.rows()); }
  Status close();

 private:
  LogWriter() = default;
  Status flush();

  std::string path_;
  std::FILE* file_ = nullptr;
  std::vector<Column> columns_;
  std::string buffer_;
};

// Writes every present column of `log` (in canonical column order).
Status write_log(const std::string& path, const Log& log);

}  // namespace ratebench::log
