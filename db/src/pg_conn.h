#pragma once
// A libpq connection for the lab store: connecting with a clear, password-
// free error, parameterised queries with owned results, binary COPY.
//
// libpq rather than libpqxx: the C API is what Debian ships with every
// server (libpq-dev), it streams rows (single-row mode) and COPY data
// without buffering a whole trial, and its error values map onto ours
// directly; libpqxx would add a dependency and exceptions for the same calls.

#include <libpq-fe.h>

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "ratebench/core/result.h"

namespace ratebench::db {
class SyncAbort;
}

namespace ratebench::db::pg {

struct ResultDeleter {
  void operator()(PGresult* r) const { PQclear(r); }
};
using Res = std::unique_ptr<PGresult, ResultDeleter>;

// A parameter in text form, or NULL.
using Param = std::optional<std::string>;
Param p(int64_t v);
Param p(double v);  // exact: printed with 17 significant digits
Param p(const std::string& v);
Param p(std::optional<int64_t> v);
Param p(std::optional<double> v);

class Conn {
 public:
  // Connects through libpq (credentials from PGPASSFILE, the service file or
  // the environment; never from ratebench's files). A malformed string is
  // bad input (exit 2), a refused login too; an unreachable server is a
  // fault (exit 3). No message carries the password.
  // With `abort`, the connection is made step by step (libpq's
  // PQconnectPoll) so that abort() stops it at once, and its socket is
  // shut down by abort() while it is open.
  static Result<Conn> connect(const std::string& conninfo, SyncAbort* abort = nullptr);
  Conn(Conn&& o) noexcept;
  Conn& operator=(Conn&& o) noexcept;
  ~Conn();

  // The connection string with any password left out, for messages.
  const std::string& display() const { return display_; }
  PGconn* raw() { return c_.get(); }

  Status exec(const std::string& sql);
  // One statement; rows in text form (binary = false) or binary. Prepared
  // on first use and kept for the connection (a report asks the same few
  // questions of every trial: parsed and planned once).
  Result<Res> query(const std::string& sql, const std::vector<Param>& params = {}, bool binary = false);
  // The name of `sql` prepared on this connection (for PQsendQueryPrepared).
  Result<std::string> prepared(const std::string& sql, int nparams);
  Error error(const std::string& what, const PGresult* r = nullptr) const;

  // COPY ... FROM STDIN (FORMAT binary): begin, put tuples, end.
  Status copy_begin(const std::string& sql);
  Status copy_put(const std::string& data);
  Status copy_end();

 private:
  struct ConnDeleter {
    void operator()(PGconn* c) const { PQfinish(c); }
  };
  Conn() = default;
  std::unique_ptr<PGconn, ConnDeleter> c_;
  std::string display_;
  std::map<std::string, std::string> prepared_;  // sql -> statement name
  SyncAbort* abort_ = nullptr;                   // holds our socket while we are open
  void release();
};

// Binary COPY tuple encoding (network byte order).
void put_i16(std::string& b, int16_t v);
void put_i32(std::string& b, int32_t v);
void put_i64(std::string& b, int64_t v);
void put_f64(std::string& b, double v);
void put_bytes(std::string& b, const void* p, size_t n);  // length-prefixed field
int64_t get_i64(const char* p);
double get_f64(const char* p);

// Text results.
inline std::string text(PGresult* r, int row, int col) {
  return std::string(PQgetvalue(r, row, col), static_cast<size_t>(PQgetlength(r, row, col)));
}
inline bool null(PGresult* r, int row, int col) { return PQgetisnull(r, row, col) != 0; }
int64_t i64(PGresult* r, int row, int col);
double f64(PGresult* r, int row, int col);

// Creates the month partition of chunks for stream_id's month ("2026-12-01") if it is missing
// (the stream of a run this login has open).
Status ensure_month_partition(Conn& c, int64_t stream_id, const std::string& month);
// Whether libpq can parse a connection string or URI (its error never quotes it).
Status check_location(const std::string& conninfo);
// "2026-12-17T08:00:00Z" -> "2026-12-01" (a malformed time -> the epoch month).
std::string month_of(const std::string& utc);

// Migrates the lab store to kPgSchemaVersion under an advisory lock.
Status migrate(Conn& c);

}  // namespace ratebench::db::pg
