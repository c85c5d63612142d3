#include "ratebench/log/csv_log.h"

#include "ratebench/core/large_array.h"

#include <fast_float/fast_float.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <thread>
#include <unordered_map>

namespace ratebench::log {

namespace {

constexpr std::array<std::string_view, kNumColumns> kColumnNames = {
    "t", "gx", "gy", "gz", "ax", "ay", "az", "table_deg", "level_x_deg", "level_y_deg", "temp_c", "pos"};

constexpr size_t kChunkBytes = size_t{1} << 20;

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::string quoted(std::string_view s) {
  constexpr size_t kMax = 40;
  std::string out = "\"";
  out.append(s.substr(0, kMax));
  if (s.size() > kMax) out += "...";
  out += "\"";
  return out;
}

}  // namespace

std::string_view column_name(Column c) { return kColumnNames[static_cast<size_t>(c)]; }

std::optional<Column> column_from_name(std::string_view name) {
  for (size_t i = 0; i < kColumnNames.size(); ++i) {
    if (kColumnNames[i] == name) return static_cast<Column>(i);
  }
  return std::nullopt;
}

std::optional<std::string> LogHeader::meta(std::string_view key) const {
  for (const auto& [k, v] : metadata) {
    if (k == key) return v;
  }
  return std::nullopt;
}

void LogHeader::set_meta(std::string key, std::string value) {
  for (auto& [k, v] : metadata) {
    if (k == key) {
      v = std::move(value);
      return;
    }
  }
  metadata.emplace_back(std::move(key), std::move(value));
}

std::string_view LogData::pos_label(size_t row) const {
  if (row >= pos.size() || pos[row] < 0) return {};
  return pos_labels[static_cast<size_t>(pos[row])];
}

int32_t LogData::intern_label(std::string_view label) {
  if (label.empty()) return -1;
  // Few distinct labels per log, and runs of equal labels: check the last first.
  if (!pos.empty() && pos.back() >= 0 && pos_labels[static_cast<size_t>(pos.back())] == label) return pos.back();
  for (size_t i = 0; i < pos_labels.size(); ++i) {
    if (pos_labels[i] == label) return static_cast<int32_t>(i);
  }
  pos_labels.emplace_back(label);
  return static_cast<int32_t>(pos_labels.size() - 1);
}

void LogData::clear() {
  for (auto& v : values) v.clear();
  pos.clear();
}

std::vector<ImuSample> imu_samples(const Log& log) {
  const LogData& d = log.data;
  const LogHeader& h = log.header;
  std::vector<ImuSample> out(d.rows());
  const Column gyro[3] = {Column::gx, Column::gy, Column::gz};
  const Column accel[3] = {Column::ax, Column::ay, Column::az};
  for (size_t i = 0; i < out.size(); ++i) {
    ImuSample& s = out[i];
    s.t_s = d[Column::t][i];
    for (int k = 0; k < 3; ++k) {
      if (h.has(gyro[k])) s.omega_b_radps[k] = d[gyro[k]][i];
      if (h.has(accel[k])) s.f_b_mps2[k] = d[accel[k]][i];
    }
    if (h.has(Column::temp_c)) s.temp_c = d[Column::temp_c][i];
  }
  return out;
}

// ---------------------------------------------------------------- reader

LogReader::LogReader(LogReader&& o) noexcept { *this = std::move(o); }

LogReader& LogReader::operator=(LogReader&& o) noexcept {
  if (this != &o) {
    if (file_) std::fclose(file_);
    header_ = std::move(o.header_);
    file_ = std::exchange(o.file_, nullptr);
    buffer_ = std::move(o.buffer_);
    begin_ = o.begin_;
    eof_ = o.eof_;
    line_ = o.line_;
    blank_line_ = o.blank_line_;
    field_column_ = std::move(o.field_column_);
    last_t_s_ = o.last_t_s_;
    have_t_ = o.have_t_;
    file_read_ = o.file_read_;
    stop_at_ = o.stop_at_;
  }
  return *this;
}

LogReader::~LogReader() {
  if (file_) std::fclose(file_);
}

Result<LogReader> LogReader::open_file(const std::string& path) {
  LogReader r;
  r.header_.source = path;
  r.file_ = std::fopen(path.c_str(), "rb");
  if (!r.file_) return Error::bad_input(path + ": cannot open: " + std::strerror(errno));
  if (Status s = r.parse_header(); !s) return s.error();
  return r;
}

Result<LogReader> LogReader::from_string(std::string name, std::string text) {
  LogReader r;
  r.header_.source = std::move(name);
  r.buffer_ = std::move(text);
  r.file_read_ = r.buffer_.size();  // all of it is in the buffer
  r.eof_ = true;
  if (Status s = r.parse_header(); !s) return s.error();
  return r;
}

Error LogReader::error_at(size_t field, std::string_view what) const {
  // Appends, not operator+: GCC 12 warns falsely (-Wrestrict) on chained +.
  std::string msg = header_.source;
  msg.append(":").append(std::to_string(line_));
  if (field > 0) {
    msg.append(":").append(std::to_string(field));
    if (field <= header_.field_names.size()) msg.append(" (").append(header_.field_names[field - 1]).append(")");
  }
  msg.append(": ").append(what);
  return Error::bad_input(std::move(msg));
}

Result<bool> LogReader::next_line(std::string_view& line) {
  for (;;) {
    if (position() >= stop_at_) return false;  // the next part's first line
    const char* base = buffer_.data() + begin_;
    const size_t avail = buffer_.size() - begin_;
    if (const void* nl = std::memchr(base, '\n', avail)) {
      const size_t len = static_cast<size_t>(static_cast<const char*>(nl) - base);
      line = std::string_view(base, len);
      begin_ += len + 1;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      ++line_;
      return true;
    }
    if (eof_) {
      if (avail == 0) return false;
      line = std::string_view(base, avail);  // last line without a newline
      begin_ = buffer_.size();
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      ++line_;
      return true;
    }
    // Keep the partial line, read the next chunk behind it.
    buffer_.erase(0, begin_);
    begin_ = 0;
    const size_t old = buffer_.size();
    buffer_.resize(old + kChunkBytes);
    const size_t got = std::fread(buffer_.data() + old, 1, kChunkBytes, file_);
    buffer_.resize(old + got);
    file_read_ += got;
    if (got < kChunkBytes) {
      if (std::ferror(file_)) return Error::fault(header_.source + ": read error: " + std::strerror(errno));
      eof_ = true;
    }
  }
}

Status LogReader::parse_header() {
  std::string_view line;
  for (;;) {
    Result<bool> more = next_line(line);
    if (!more) return more.error();
    if (!*more) return error_at(0, "no header line (expected a line naming the columns, e.g. t,gx,gy,gz,ax,ay,az)");
    if (line.empty()) continue;  // blank lines among the leading comments are harmless
    if (line.front() != '#') break;
    std::string_view text = trim(line.substr(1));
    const size_t eq = text.find('=');
    const std::string_view key = eq == std::string_view::npos ? std::string_view{} : trim(text.substr(0, eq));
    if (!key.empty() && key.find(' ') == std::string_view::npos) {  // "key=value", not prose with an '='
      header_.set_meta(std::string(key), std::string(trim(text.substr(eq + 1))));
    } else {
      header_.comments.emplace_back(text);
    }
  }

  size_t field = 0;
  for (size_t start = 0; start <= line.size();) {
    size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) comma = line.size();
    const std::string_view name = trim(line.substr(start, comma - start));
    ++field;
    header_.field_names.emplace_back(name);
    if (name.empty()) return error_at(field, "empty column name in the header");
    if (const auto c = column_from_name(name)) {
      if (header_.has(*c)) return error_at(field, "column " + std::string(name) + " appears twice");
      header_.present |= bit(*c);
      field_column_.push_back(static_cast<int>(*c));
    } else {
      header_.warnings.push_back(header_.source + ":" + std::to_string(line_) + ":" + std::to_string(field) +
                                 ": unknown column " + quoted(name) + " is ignored");
      field_column_.push_back(-1);
    }
    start = comma + 1;
  }
  if (!header_.has(Column::t)) return error_at(0, "missing required column t (time, s)");
  if ((header_.present & (kGyroColumns | kAccelColumns)) == 0) {
    return error_at(0, "no sensor column: the log needs at least one of gx gy gz (rad/s) or ax ay az (m/s^2)");
  }
  return Status::success();
}

Status LogReader::parse_row(std::string_view line, LogData& out) {
  const size_t nfields = field_column_.size();
  const char* p = line.data();
  const char* const end = p + line.size();
  size_t field = 0;
  double t_s = 0.0;
  for (;;) {
    if (field >= nfields) {
      return error_at(field + 1, "too many fields: the header names " + std::to_string(nfields) + " columns");
    }
    const int col = field_column_[field];
    const char* comma = static_cast<const char*>(std::memchr(p, ',', static_cast<size_t>(end - p)));
    const char* fend = comma ? comma : end;
    if (col == static_cast<int>(Column::pos)) {
      out.pos.push_back(out.intern_label(trim(std::string_view(p, static_cast<size_t>(fend - p)))));
    } else if (col >= 0) {
      const char* b = p;
      const char* e = fend;
      while (b < e && (*b == ' ' || *b == '\t')) ++b;
      while (e > b && (e[-1] == ' ' || e[-1] == '\t')) --e;
      double v = 0.0;
      const auto res = fast_float::from_chars(b, e, v);
      if (b == e) return error_at(field + 1, "empty value");
      if (res.ec != std::errc() || res.ptr != e) {
        return error_at(field + 1, "non-numeric value " + quoted(std::string_view(b, static_cast<size_t>(e - b))));
      }
      if (!std::isfinite(v)) {
        return error_at(field + 1, "NaN or infinity " + quoted(std::string_view(b, static_cast<size_t>(e - b))) +
                                       " (record a finite value or drop the sample)");
      }
      out.values[static_cast<size_t>(col)].push_back(v);
      if (col == static_cast<int>(Column::t)) t_s = v;
    }
    ++field;
    if (!comma) break;
    p = comma + 1;
  }
  if (field != nfields) {
    return error_at(field, "too few fields: " + std::to_string(field) + " of " + std::to_string(nfields));
  }
  if (have_t_ && !(t_s > last_t_s_)) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "time does not increase (%.9g after %.9g)", t_s, last_t_s_);
    const auto it = std::find(field_column_.begin(), field_column_.end(), static_cast<int>(Column::t));
    return error_at(static_cast<size_t>(it - field_column_.begin()) + 1, buf);
  }
  last_t_s_ = t_s;
  have_t_ = true;
  return Status::success();
}

Result<size_t> LogReader::read(LogData& out, size_t max_rows) {
  size_t n = 0;
  std::string_view line;
  while (n < max_rows) {
    Result<bool> more = next_line(line);
    if (!more) return more.error();
    if (!*more) break;
    if (line.empty()) {
      if (blank_line_ == 0) blank_line_ = line_;
      continue;
    }
    if (blank_line_ != 0) {
      const size_t here = line_;
      line_ = blank_line_;
      Error e = error_at(0, "blank line inside the data (next data at line " + std::to_string(here) + ")");
      line_ = here;
      return e;
    }
    if (line.front() == '#') return error_at(0, "comment line after the header (comments go before it)");
    const size_t before = out.rows();
    if (Status s = parse_row(line, out); !s) {
      // Drop the partial row so `out` holds whole rows only.
      for (auto& v : out.values) {
        if (v.size() > before) v.resize(before);
      }
      if (out.pos.size() > before) out.pos.resize(before);
      return s.error();
    }
    ++n;
  }
  return n;
}

Result<LogReader> LogReader::part_from(const std::string& path, uint64_t offset) const {
  LogReader r;
  r.header_ = header_;
  r.header_.warnings.clear();  // said once, by the first part
  r.field_column_ = field_column_;
  r.file_ = std::fopen(path.c_str(), "rb");
  if (!r.file_ || std::fseek(r.file_, static_cast<long>(offset), SEEK_SET) != 0)
    return Error::bad_input(path + ": cannot open: " + std::strerror(errno));
  r.file_read_ = offset;
  return r;
}

namespace {

uint64_t file_bytes(const std::string& path) {
  std::error_code ec;
  const uint64_t size = std::filesystem::file_size(path, ec);
  return ec ? 0 : size;
}

// Reads rows until the reader's end. After the first few thousand rows the
// columns are reserved for the rows that `end_byte` implies (2 % spare), so
// that a large log is not copied at every doubling of its columns and is
// written into huge pages; a short estimate only means the vectors grow.
Status read_all(LogReader& r, LogData& d, uint64_t end_byte) {
  constexpr size_t kProbeRows = 4096;
  const uint64_t begin = r.position();
  bool reserved = false;
  for (;;) {
    Result<size_t> n = r.read(d, reserved ? size_t{1} << 16 : kProbeRows);
    if (!n) return n.error();
    if (*n == 0) return Status::success();
    const uint64_t used = r.position() - begin;
    if (!reserved && used > 0 && end_byte > r.position()) {
      const double rows =
          static_cast<double>(d.rows()) * static_cast<double>(end_byte - begin) / static_cast<double>(used);
      const auto want = static_cast<size_t>(rows * 1.02) + 16;
      for (auto& v : d.values) {
        if (!v.empty()) reserve_large(v, want);
      }
    }
    reserved = true;
  }
}

Result<Log> read_log_sequential(const std::string& path) {
  Result<LogReader> reader = LogReader::open_file(path);
  if (!reader) return reader.error();
  Log log;
  log.header = reader->header();
  if (Status s = read_all(*reader, log.data, file_bytes(path)); !s) return s.error();
  return log;
}

}  // namespace

Result<Log> read_log(const std::string& path) {
  constexpr uint64_t kSplitBytes = uint64_t{32} << 20;  // below this a second thread does not pay
  Result<LogReader> reader = LogReader::open_file(path);
  if (!reader) return reader.error();
  std::error_code ec;
  const uint64_t size = std::filesystem::file_size(path, ec);
  const uint64_t data_begin = reader->position();
  if (ec || size < data_begin + kSplitBytes || std::thread::hardware_concurrency() < 2 ||
      reader->header().has(Column::pos)) {  // labels are numbered in first-seen order: one pass
    return read_log_sequential(path);
  }
  // The second part starts at the first line start after the middle.
  uint64_t split = 0;
  {
    std::FILE* f = std::fopen(path.c_str(), "rb");
    const uint64_t mid = data_begin + (size - data_begin) / 2;
    if (f && std::fseek(f, static_cast<long>(mid), SEEK_SET) == 0) {
      std::string probe(1 << 16, '\0');
      const size_t got = std::fread(probe.data(), 1, probe.size(), f);
      if (const void* nl = std::memchr(probe.data(), '\n', got))
        split = mid + static_cast<uint64_t>(static_cast<const char*>(nl) - probe.data()) + 1;
    }
    if (f) std::fclose(f);
  }
  if (split == 0 || split >= size) return read_log_sequential(path);
  Result<LogReader> second = reader->part_from(path, split);
  if (!second) return read_log_sequential(path);
  reader->stop_at_ = split;
  Log log;
  log.header = reader->header();
  LogData tail;
  Status second_ok = Status::success();
  // The first part's columns are reserved for the whole file: the second's are appended to them.
  std::thread worker([&] { second_ok = read_all(*second, tail, size); });
  const Status first_ok = read_all(*reader, log.data, size);
  worker.join();
  const auto& t1 = log.data[Column::t];
  const auto& t2 = tail[Column::t];
  // What only one pass can judge: an error (its line number counts from the
  // file's start), a blank line before the join, time not increasing across it.
  if (!first_ok || !second_ok || reader->blank_line_ != 0 || t1.empty() || t2.empty() || !(t2.front() > t1.back())) {
    return read_log_sequential(path);
  }
  for (size_t c = 0; c < log.data.values.size(); ++c) {
    log.data.values[c].insert(log.data.values[c].end(), tail.values[c].begin(), tail.values[c].end());
  }
  return log;
}

// ---------------------------------------------------------------- writer

LogWriter::LogWriter(LogWriter&& o) noexcept { *this = std::move(o); }

LogWriter& LogWriter::operator=(LogWriter&& o) noexcept {
  if (this != &o) {
    if (file_) std::fclose(file_);
    path_ = std::move(o.path_);
    file_ = std::exchange(o.file_, nullptr);
    columns_ = std::move(o.columns_);
    buffer_ = std::move(o.buffer_);
  }
  return *this;
}

LogWriter::~LogWriter() {
  if (file_) (void)close();
}

Result<LogWriter> LogWriter::create(const std::string& path, const LogHeader& header, std::vector<Column> columns) {
  LogWriter w;
  w.path_ = path;
  w.columns_ = std::move(columns);
  w.file_ = std::fopen(path.c_str(), "wb");
  if (!w.file_) return Error::fault(path + ": cannot create: " + std::strerror(errno));
  for (const auto& c : header.comments) w.buffer_ += "# " + c + "\n";
  for (const auto& [k, v] : header.metadata) w.buffer_ += "# " + k + "=" + v + "\n";
  for (size_t i = 0; i < w.columns_.size(); ++i) {
    if (i) w.buffer_ += ',';
    w.buffer_ += column_name(w.columns_[i]);
  }
  w.buffer_ += '\n';
  return w;
}

Status LogWriter::append(const LogData& data, size_t begin, size_t end) {
  char num[32];
  for (size_t row = begin; row < end; ++row) {
    for (size_t i = 0; i < columns_.size(); ++i) {
      if (i) buffer_ += ',';
      const Column c = columns_[i];
      if (c == Column::pos) {
        buffer_ += data.pos_label(row);
      } else {
        // Shortest representation that reads back to the same double.
        const auto res = std::to_chars(num, num + sizeof num, data[c][row]);
        buffer_.append(num, res.ptr);
      }
    }
    buffer_ += '\n';
    if (buffer_.size() >= kChunkBytes) {
      if (Status s = flush(); !s) return s;
    }
  }
  return Status::success();
}

Status LogWriter::flush() {
  if (!file_) return Error::fault(path_ + ": write after close");
  if (!buffer_.empty() && std::fwrite(buffer_.data(), 1, buffer_.size(), file_) != buffer_.size()) {
    return Error::fault(path_ + ": write error: " + std::strerror(errno));
  }
  buffer_.clear();
  return Status::success();
}

Status LogWriter::close() {
  if (!file_) return Status::success();
  Status s = flush();
  const int rc = std::fclose(file_);
  file_ = nullptr;
  if (!s) return s;
  if (rc != 0) return Error::fault(path_ + ": close error: " + std::strerror(errno));
  return Status::success();
}

Status write_log(const std::string& path, const Log& log) {
  std::vector<Column> columns;
  for (int c = 0; c < kNumColumns; ++c) {
    if (log.header.has(static_cast<Column>(c))) columns.push_back(static_cast<Column>(c));
  }
  Result<LogWriter> w = LogWriter::create(path, log.header, columns);
  if (!w) return w.error();
  if (Status s = w->append(log.data); !s) return s;
  return w->close();
}

void append_imu_sample(LogData& d, const ImuSample& s) {
  d[Column::t].push_back(s.t_s);
  d[Column::gx].push_back(s.omega_b_radps.x());
  d[Column::gy].push_back(s.omega_b_radps.y());
  d[Column::gz].push_back(s.omega_b_radps.z());
  d[Column::ax].push_back(s.f_b_mps2.x());
  d[Column::ay].push_back(s.f_b_mps2.y());
  d[Column::az].push_back(s.f_b_mps2.z());
  d[Column::temp_c].push_back(s.temp_c);
}

}  // namespace ratebench::log
