// db::Store: the facade over the two backends (backend.h), and what both
// share: the chunk encoding, the trial header's JSON, ids.
#include "ratebench/db/store.h"

#include <openssl/evp.h>
#include <openssl/rand.h>

#include <algorithm>
#include <cassert>
#include <cctype>
#include <cstring>
#include <nlohmann/json.hpp>

#include "backend.h"
#include "ratebench/core/clock.h"

namespace ratebench::db {

std::string utc_now() { return iso8601_utc(std::chrono::system_clock::now()); }

namespace {
constexpr char kHex[] = "0123456789abcdef";
}

// SHA-256 of a string as lowercase hex (libcrypto): the hash that identifies
// a procedure's text in the runs table.
std::string sha256_hex(const std::string& data) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  const int ok = EVP_Digest(data.data(), data.size(), md, &n, EVP_sha256(), nullptr);
  assert(ok == 1 && n == 32);  // SHA-256 is always available in libcrypto
  (void)ok;
  std::string hex;
  hex.reserve(2 * n);
  for (unsigned int i = 0; i < n; ++i) {
    hex += kHex[md[i] >> 4];
    hex += kHex[md[i] & 0xf];
  }
  return hex;
}

std::string new_uuid() {
  unsigned char b[16];
  const int ok = RAND_bytes(b, sizeof b);
  assert(ok == 1);  // the OS's entropy source; without it nothing here is safe
  (void)ok;
  b[6] = static_cast<unsigned char>((b[6] & 0x0f) | 0x40);  // version 4
  b[8] = static_cast<unsigned char>((b[8] & 0x3f) | 0x80);  // RFC 4122 variant
  std::string s;
  for (int i = 0; i < 16; ++i) {
    if (i == 4 || i == 6 || i == 8 || i == 10) s += '-';
    s += kHex[b[i] >> 4];
    s += kHex[b[i] & 0xf];
  }
  return s;
}

std::string columns_text(const std::vector<log::Column>& cols) {
  std::string s;
  for (size_t i = 0; i < cols.size(); ++i) {
    if (i) s += ',';
    s += log::column_name(cols[i]);
  }
  return s;
}

std::vector<log::Column> parse_columns(const std::string& text) {
  std::vector<log::Column> out;
  size_t start = 0;
  while (start <= text.size()) {
    size_t comma = text.find(',', start);
    if (comma == std::string::npos) comma = text.size();
    if (auto c = log::column_from_name(text.substr(start, comma - start))) out.push_back(*c);
    start = comma + 1;
  }
  return out;
}

void parse_header_json(const std::string& text, log::LogHeader* h) {
  const auto j = nlohmann::json::parse(text, nullptr, false);
  // Written by import_log: {"comments": [...], "metadata": [[key, value], ...]};
  // anything else in the column is ignored rather than trusted.
  if (!j.is_object()) return;
  if (const auto c = j.find("comments"); c != j.end() && c->is_array()) {
    for (const auto& x : *c) {
      if (x.is_string()) h->comments.push_back(x.get<std::string>());
    }
  }
  if (const auto m = j.find("metadata"); m != j.end() && m->is_array()) {
    for (const auto& kv : *m) {
      if (kv.is_array() && kv.size() == 2 && kv[0].is_string() && kv[1].is_string()) {
        h->metadata.emplace_back(kv[0].get<std::string>(), kv[1].get<std::string>());
      }
    }
  }
}

bool decode_chunk(const std::vector<log::Column>& cols, size_t n, const unsigned char* p, size_t bytes,
                  log::LogData* block) {
  size_t expected = 0;
  for (auto col : cols) expected += n * (col == log::Column::pos ? sizeof(int32_t) : sizeof(double));
  if (bytes != expected) return false;
  block->clear();
  for (auto col : cols) {
    if (col == log::Column::pos) {
      block->pos.resize(n);
      std::memcpy(block->pos.data(), p, n * sizeof(int32_t));
      p += n * sizeof(int32_t);
    } else {
      auto& v = (*block)[col];
      v.resize(n);
      std::memcpy(v.data(), p, n * sizeof(double));
      p += n * sizeof(double);
    }
  }
  return true;
}

bool is_lab_uri(const std::string& where) {
  // A URI (libpq takes the scheme in any case), or what starts as one: a
  // malformed one still goes to libpq, whose error never quotes a password.
  std::string lower;
  for (char c : where.substr(0, 11)) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (lower.rfind("postgres", 0) == 0 && where.find(':') != std::string::npos) return true;
  // A libpq keyword/value string: "service=lab", "host=h dbname=d", "user=u password=p ...".
  size_t k = where.find_first_not_of(' ');
  if (k == std::string::npos) return false;
  const size_t key_end = where.find_first_not_of("abcdefghijklmnopqrstuvwxyz_", k);
  return key_end != std::string::npos && key_end > k && where.find_first_not_of(' ', key_end) != std::string::npos &&
         where[where.find_first_not_of(' ', key_end)] == '=';
}

std::string redact_secrets(std::string s) {
  constexpr const char* kMask = "***";
  // scheme://user:PASSWORD@host: a password follows the first : when it
  // comes before the first @, and runs to the last @ before the line or the
  // next URI ends (libpq takes a password with an unencoded / @ space or
  // quote: masking too much is safe, too little is not).
  for (size_t at = s.find("://"); at != std::string::npos; at = s.find("://", at + 3)) {
    const size_t start = at + 3, end = std::min({s.find('\n', start), s.find("://", start), s.size()});
    const size_t first_at = s.find('@', start), colon = s.find(':', start);
    if (first_at >= end || colon > first_at) continue;  // no @, or a user without a password
    const size_t user_end = s.rfind('@', end - 1);
    s.replace(colon + 1, user_end - colon - 1, kMask);
  }
  // password=VALUE, PASSWORD = 'quoted value' (libpq keywords; a URI's
  // query, whose keys libpq percent-decodes: pass%77ord= is one too). The
  // key is matched on the text decoded and case-folded; each match is masked
  // from the last back, so the earlier ones' places still hold.
  std::string key;
  std::vector<size_t> from;  // key[i] came from s[from[i]]
  for (size_t i = 0; i < s.size(); ++i) {
    from.push_back(i);
    if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
        std::isxdigit(static_cast<unsigned char>(s[i + 2]))) {
      key += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
      i += 2;
    } else {
      key += s[i];
    }
  }
  for (char& c : key) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  std::vector<size_t> key_ends;  // in s, just after each "password"
  for (size_t at = key.find("password"); at != std::string::npos; at = key.find("password", at + 1))
    key_ends.push_back(at + 8 < from.size() ? from[at + 8] : s.size());
  for (auto it = key_ends.rbegin(); it != key_ends.rend(); ++it) {
    size_t v = s.find_first_not_of(" \t", *it);
    if (v == std::string::npos || s[v] != '=') continue;
    v = s.find_first_not_of(" \t", v + 1);
    if (v == std::string::npos) continue;
    size_t end = v;
    if (s[v] == '\'' || s[v] == '"') {  // quoted (libpq's '...' with \ escapes), to its closing quote
      const char q = s[v];
      for (end = v + 1; end < s.size() && s[end] != q; ++end)
        if (s[end] == '\\') ++end;
      end = std::min(end + 1, s.size());
    } else {  // to a space (libpq's \ escapes one) or the next URI parameter
      for (end = v; end < s.size() && std::string_view(" &\t\n").find(s[end]) == std::string_view::npos; ++end)
        if (s[end] == '\\') ++end;
      end = std::min(end, s.size());
    }
    s.replace(v, end - v, kMask);
  }
  return s;
}

// ------------------------------------------------------------------ Store

Store::Store(std::unique_ptr<Backend> b) : b_(std::move(b)) {}
Store::Store(Store&&) noexcept = default;
Store& Store::operator=(Store&&) noexcept = default;
Store::~Store() = default;

Result<Store> Store::open(const std::string& where) {
  Result<std::unique_ptr<Backend>> b = is_lab_uri(where) ? open_postgres(where) : open_sqlite(where);
  if (!b) return b.error();
  return Store(std::move(*b));
}

int Store::schema_version() { return b_->schema_version(); }
const std::string& Store::path() const { return b_->path(); }
bool Store::is_lab_store() const { return b_->is_lab_store(); }
void Store::restrict_to_bench(const std::string& bench_name) { bench_ = bench_name; }

Result<int64_t> Store::imu(const std::string& serial, const std::string& model) { return b_->imu(serial, model); }
Result<int64_t> Store::bench(const std::string& name, const std::string& bench_file) {
  return b_->bench(name, bench_file);
}
Result<int64_t> Store::add_instrument(int64_t bench_id, const InstrumentRow& row, std::optional<int64_t> run_id) {
  return b_->add_instrument(bench_id, row, run_id);
}
Status Store::update_instrument(int64_t instrument_id, const InstrumentRow& row) {
  return b_->update_instrument(instrument_id, row);
}
Result<int64_t> Store::begin_run(const RunInfo& info) { return b_->begin_run(info); }
Status Store::end_run(int64_t run_id, const std::string& outcome, const std::string& reason) {
  return b_->end_run(run_id, outcome, reason);
}
Result<int64_t> Store::begin_trial(const TrialInfo& info) { return b_->begin_trial(info); }
Status Store::end_trial(int64_t trial_id, const std::string& state) { return b_->end_trial(trial_id, state); }
Result<int64_t> Store::add_step(int64_t run_id, std::optional<int64_t> trial_id, int seq, const std::string& name,
                                const std::string& kind) {
  return b_->add_step(run_id, trial_id, seq, name, kind);
}
Status Store::end_step(int64_t step_id, const std::string& outcome, const std::string& detail_json) {
  return b_->end_step(step_id, outcome, detail_json);
}
Result<int64_t> Store::add_measurement(const Measurement& m) { return b_->add_measurement(m); }
Result<std::vector<int64_t>> Store::add_measurements(const std::vector<Measurement>& ms) {
  return b_->add_measurements(ms);
}
Status Store::add_event(std::optional<int64_t> run_id, std::optional<int64_t> trial_id, const std::string& kind,
                        const std::string& message) {
  return b_->add_event(run_id, trial_id, kind, message);
}
Result<StreamWriter> Store::open_stream(int64_t trial_id, const std::string& kind, std::vector<log::Column> columns,
                                        double rate_hz, double chunk_s, int commit_chunks) {
  return b_->open_stream(trial_id, kind, std::move(columns), rate_hz, chunk_s, commit_chunks);
}

Status Store::for_each_chunk(int64_t trial_id,
                             const std::function<Status(const log::LogHeader&, const log::LogData&)>& fn) {
  return b_->for_each_chunk(trial_id, fn);
}

Result<log::Log> Store::read_trial(int64_t trial_id) {
  log::Log out;
  bool first = true;
  Status s = for_each_chunk(trial_id, [&](const log::LogHeader& h, const log::LogData& block) {
    if (first) {
      out.header = h;
      out.data.pos_labels = block.pos_labels;
      first = false;
    }
    for (int c = 0; c < log::kNumNumericColumns; ++c) {
      auto& dst = out.data.values[static_cast<size_t>(c)];
      const auto& src = block.values[static_cast<size_t>(c)];
      dst.insert(dst.end(), src.begin(), src.end());
    }
    out.data.pos.insert(out.data.pos.end(), block.pos.begin(), block.pos.end());
    return Status::success();
  });
  if (!s) return s.error();
  if (first) {  // a trial without chunks: still its header
    Result<log::LogHeader> h = b_->trial_header(trial_id);
    if (!h) return h.error();
    out.header = *h;
  }
  return out;
}

Result<std::vector<ChunkSummary>> Store::chunk_summaries(int64_t trial_id, std::vector<log::Column>* columns) {
  return b_->chunk_summaries(trial_id, columns);
}
Result<std::vector<TrialRow>> Store::trials(const std::string& imu_serial, const std::string& from_utc,
                                            const std::string& to_utc) {
  return b_->trials(imu_serial, from_utc, to_utc, bench_);
}
Result<std::vector<RunRow>> Store::runs() { return b_->runs(); }
Result<std::vector<std::pair<std::string, std::string>>> Store::imus() { return b_->imus(); }
Result<std::vector<std::pair<int64_t, std::string>>> Store::benches() { return b_->benches(); }
Result<std::vector<Measurement>> Store::measurements(int64_t trial_id) { return b_->measurements(trial_id); }
Result<RunProvenance> Store::run_provenance(int64_t run_id) { return b_->run_provenance(run_id); }
Result<std::string> Store::integrity_check() { return b_->integrity_check(); }

}  // namespace ratebench::db
