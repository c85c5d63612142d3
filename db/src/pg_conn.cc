#include "pg_conn.h"

#include <poll.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <utility>

#include "ratebench/db/sync.h"
#include "schema.h"

namespace ratebench::db::pg {

Param p(int64_t v) { return std::to_string(v); }
Param p(double v) {
  char b[40];
  auto r = std::to_chars(b, b + sizeof b, v);  // shortest round-trip form: exact
  return std::string(b, r.ptr);
}
Param p(const std::string& v) { return v; }
Param p(std::optional<int64_t> v) { return v ? p(*v) : std::nullopt; }
Param p(std::optional<double> v) { return v ? p(*v) : std::nullopt; }

namespace {

// libpq's messages can quote what it could not parse ("invalid percent-
// encoded token: "..."") and that may be a password: drop quoted text.
std::string unquoted(std::string m) {
  std::string out;
  bool in = false;
  for (char ch : m) {
    if (ch == '"') {
      if (!in) out += "\"...\"";
      in = !in;
      continue;
    }
    if (!in) out += ch;
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

// The connection string as keyword=value pairs without the password.
std::string display_of(PQconninfoOption* opts) {
  std::string s;
  for (PQconninfoOption* o = opts; o && o->keyword; ++o) {
    if (!o->val || !*o->val) continue;
    const std::string k = o->keyword;
    if (k == "password" || k == "sslpassword") continue;
    if (k != "host" && k != "hostaddr" && k != "port" && k != "dbname" && k != "user" && k != "service" &&
        k != "sslmode")
      continue;
    if (!s.empty()) s += ' ';
    // A URI whose password holds an unencoded / or @ parses with the
    // password inside another field: a value with an @ is not shown.
    s += k + "=" + (std::string(o->val).find('@') == std::string::npos ? std::string(o->val) : "(not shown)");
  }
  return "postgresql store (" + s + ")";
}

}  // namespace

Conn::Conn(Conn&& o) noexcept
    : c_(std::move(o.c_)),
      display_(std::move(o.display_)),
      prepared_(std::move(o.prepared_)),
      abort_(std::exchange(o.abort_, nullptr)) {}

Conn& Conn::operator=(Conn&& o) noexcept {
  if (this != &o) {
    release();
    c_ = std::move(o.c_);
    display_ = std::move(o.display_);
    prepared_ = std::move(o.prepared_);
    abort_ = std::exchange(o.abort_, nullptr);
  }
  return *this;
}

Conn::~Conn() { release(); }

void Conn::release() {
  if (abort_ && c_) abort_->detach(PQsocket(c_.get()));
  abort_ = nullptr;
  c_.reset();
}

Status check_location(const std::string& conninfo) {
  char* err = nullptr;
  PQconninfoOption* opts = PQconninfoParse(conninfo.c_str(), &err);
  if (!opts) {
    std::string m = err ? unquoted(err) : "out of memory";
    PQfreemem(err);
    return Error::bad_input("not a PostgreSQL connection string or URI: " + m);
  }
  PQconninfoFree(opts);
  // A URI password with an unencoded / ? or # ends its user-info there, and
  // libpq parses the rest of it as the host, the port or the database:
  // refused before any of them is shown or sent.
  if (const size_t at = conninfo.find("://"); at != std::string::npos) {
    const size_t colon = conninfo.find(':', at + 3), first_at = conninfo.find('@', at + 3);
    const size_t last_at = conninfo.rfind('@');
    if (first_at != std::string::npos && colon < first_at &&
        (last_at != first_at || conninfo.substr(colon, last_at - colon).find_first_of("/?#") != std::string::npos))
      return Error::bad_input(
          "a PostgreSQL URI whose password holds an unencoded @ / ? or # (not repeated here): percent-encode it "
          "(%40 %2F %3F %23), or give the password through ~/.pgpass or PGPASSFILE");
  }
  return Status::success();
}

Result<Conn> Conn::connect(const std::string& conninfo, SyncAbort* abort) {
  if (Status s = check_location(conninfo); !s) return s.error();
  char* err = nullptr;
  PQconninfoOption* opts = PQconninfoParse(conninfo.c_str(), &err);
  if (!opts) {
    PQfreemem(err);
    return Error::bad_input("not a PostgreSQL connection string or URI");
  }
  Conn c;
  c.display_ = display_of(opts);
  // A server that does not answer must not hang a bench: libpq's
  // connect_timeout, unless the string gives its own.
  int timeout_s = 10;  // as libpq: 0 waits for ever (abort still stops it), at least 2
  for (PQconninfoOption* o = opts; o && o->keyword; ++o)
    if (std::string(o->keyword) == "connect_timeout" && o->val && *o->val) timeout_s = std::atoi(o->val);
  timeout_s = timeout_s <= 0 ? 365 * 86400 : std::max(2, timeout_s);
  PQconninfoFree(opts);
  const char* keys[] = {"connect_timeout", "application_name", "dbname", nullptr};
  const char* vals[] = {"10", "ratebench", conninfo.c_str(), nullptr};
  const auto stopped = [&c] { return Error::fault(c.display_ + ": cannot connect: the sync was stopped"); };
  if (!abort) {
    c.c_.reset(PQconnectdbParams(keys, vals, 1));
  } else {
    // Step by step, looking at `abort` every 50 ms (the libpq loop of PQconnectPoll).
    if (abort->aborted()) return stopped();
    c.c_.reset(PQconnectStartParams(keys, vals, 1));
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(timeout_s);
    PostgresPollingStatusType st = PGRES_POLLING_WRITING;
    while (c.c_ && PQstatus(c.c_.get()) != CONNECTION_BAD && st != PGRES_POLLING_OK && st != PGRES_POLLING_FAILED) {
      pollfd p{PQsocket(c.c_.get()), static_cast<short>(st == PGRES_POLLING_READING ? POLLIN : POLLOUT), 0};
      const int ready = ::poll(&p, 1, 50);
      if (abort->aborted()) return stopped();
      if (ready == 0 && std::chrono::steady_clock::now() > deadline)
        return Error::fault(c.display_ + ": cannot connect: timeout expired");
      if (ready != 0) st = PQconnectPoll(c.c_.get());
    }
  }
  if (!c.c_) return Error::fault(c.display_ + ": out of memory");
  if (PQstatus(c.c_.get()) != CONNECTION_OK) {
    // libpq's connection errors name hosts, users and services, never a
    // password (the parse errors above are the ones that quote input).
    std::string m = PQerrorMessage(c.c_.get());
    while (!m.empty() && (m.back() == '\n' || m.back() == ' ')) m.pop_back();
    // What the user must fix (a login refused, a missing database or service
    // definition, a bad option value) is bad input; a server out of reach a fault.
    // Judged on libpq's own words, not the names it quotes (a host called
    // "invalid-db" is not an invalid option).
    const std::string words = unquoted(m);
    bool user_error = false;
    for (const char* k : {"authentication", "password", "no pg_hba.conf entry", "does not exist",
                          "definition of service", "invalid", "service file"})
      user_error = user_error || words.find(k) != std::string::npos;
    const std::string msg = c.display_ + ": cannot connect: " + m;
    return user_error ? Error::bad_input(msg +
                                         " (credentials come from PGPASSFILE, the service file or PG* "
                                         "environment variables)")
                      : Error::fault(msg);
  }
  if (abort) {
    abort->attach(PQsocket(c.c_.get()));
    c.abort_ = abort;
  }
  // lock_timeout: a lock another session holds (a migration, a month's
  // partition) is waited for a minute, not for ever.
  if (Status s = c.exec("SET client_min_messages = warning; SET DateStyle = ISO; SET lock_timeout = '60s'"); !s)
    return s.error();
  return c;
}

namespace {
constexpr const char* kRolesHint =
    " (the lab store's roles, docs/schema.md \"Roles\": a bench adds only to its own running runs, and its role "
    "needs EXECUTE on each ratebench_ function, which the owner grants)";
}  // namespace

Error Conn::error(const std::string& what, const PGresult* r) const {
  const std::string msg = display_ + ": " + what + ": " + unquoted(PQerrorMessage(c_.get()));
  // Refused by the lab's roles (a GRANT missing, or another login's run):
  // the lab's to set up, not a fault of the bench.
  const char* state = r ? PQresultErrorField(r, PG_DIAG_SQLSTATE) : nullptr;
  if (state && std::string(state) == kPgBadDataState) return Error::bad_input(msg);
  if (state && std::string(state) == "42501") {
    return Error::bad_input(msg + kRolesHint);
  }
  return Error::fault(msg);
}

Status Conn::exec(const std::string& sql) {
  Res r(PQexec(c_.get(), sql.c_str()));
  const auto st = PQresultStatus(r.get());
  if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK) return error(sql.substr(0, sql.find_first_of("\n(")), r.get());
  return Status::success();
}

Result<std::string> Conn::prepared(const std::string& sql, int nparams) {
  if (auto it = prepared_.find(sql); it != prepared_.end()) return it->second;
  const std::string name = "rb" + std::to_string(prepared_.size());
  Res r(PQprepare(c_.get(), name.c_str(), sql.c_str(), nparams, nullptr));
  if (PQresultStatus(r.get()) != PGRES_COMMAND_OK) return error(sql.substr(0, sql.find_first_of("\n(")));
  prepared_.emplace(sql, name);
  return name;
}

Result<Res> Conn::query(const std::string& sql, const std::vector<Param>& params, bool binary) {
  std::vector<const char*> v;
  v.reserve(params.size());
  for (const auto& x : params) v.push_back(x ? x->c_str() : nullptr);
  Result<std::string> name = prepared(sql, static_cast<int>(v.size()));
  if (!name) return name.error();
  Res r(
      PQexecPrepared(c_.get(), name->c_str(), static_cast<int>(v.size()), v.data(), nullptr, nullptr, binary ? 1 : 0));
  const auto st = PQresultStatus(r.get());
  if (st != PGRES_COMMAND_OK && st != PGRES_TUPLES_OK) return error(sql.substr(0, sql.find_first_of("\n(")), r.get());
  return r;
}

Status Conn::copy_begin(const std::string& sql) {
  Res r(PQexec(c_.get(), sql.c_str()));
  if (PQresultStatus(r.get()) != PGRES_COPY_IN) return error("COPY", r.get());
  static const char kHeader[] = "PGCOPY\n\377\r\n\0";
  std::string h(kHeader, 11);
  put_i32(h, 0);  // flags
  put_i32(h, 0);  // header extension length
  return copy_put(h);
}

Status Conn::copy_put(const std::string& data) {
  if (PQputCopyData(c_.get(), data.data(), static_cast<int>(data.size())) != 1) return error("COPY data");
  return Status::success();
}

Status Conn::copy_end() {
  std::string t;
  put_i16(t, -1);
  if (Status s = copy_put(t); !s) return s;
  if (PQputCopyEnd(c_.get(), nullptr) != 1) return error("COPY end");
  Status out = Status::success();
  while (PGresult* r = PQgetResult(c_.get())) {
    if (PQresultStatus(r) != PGRES_COMMAND_OK && out) out = error("COPY", r);
    PQclear(r);
  }
  return out;
}

void put_i16(std::string& b, int16_t v) {
  const auto u = static_cast<uint16_t>(v);
  b += static_cast<char>(u >> 8);
  b += static_cast<char>(u & 0xff);
}
void put_i32(std::string& b, int32_t v) {
  const auto u = static_cast<uint32_t>(v);
  for (int s = 24; s >= 0; s -= 8) b += static_cast<char>((u >> s) & 0xff);
}
void put_i64(std::string& b, int64_t v) {
  const auto u = static_cast<uint64_t>(v);
  for (int s = 56; s >= 0; s -= 8) b += static_cast<char>((u >> s) & 0xff);
}
void put_f64(std::string& b, double v) { put_i64(b, std::bit_cast<int64_t>(v)); }
void put_bytes(std::string& b, const void* p, size_t n) {
  put_i32(b, static_cast<int32_t>(n));
  b.append(static_cast<const char*>(p), n);
}
int64_t get_i64(const char* p) {
  uint64_t u = 0;
  for (int i = 0; i < 8; ++i) u = (u << 8) | static_cast<unsigned char>(p[i]);
  return static_cast<int64_t>(u);
}
double get_f64(const char* p) { return std::bit_cast<double>(get_i64(p)); }

int64_t i64(PGresult* r, int row, int col) { return std::strtoll(PQgetvalue(r, row, col), nullptr, 10); }
double f64(PGresult* r, int row, int col) { return std::strtod(PQgetvalue(r, row, col), nullptr); }

std::string month_of(const std::string& utc) {
  int y = 0, m = 0;
  if (std::sscanf(utc.c_str(), "%4d-%2d", &y, &m) != 2 || y < 1970 || y > 9999 || m < 1 || m > 12) {
    y = 1970;
    m = 1;
  }
  char b[48];
  std::snprintf(b, sizeof b, "%04d-%02d-01", y, m);
  return b;
}

Status ensure_month_partition(Conn& c, int64_t stream_id, const std::string& month) {
  // Attached (a month the owner detached to archive is the function's to report).
  Result<Res> have = c.query(
      "SELECT 1 FROM pg_inherits i JOIN pg_class c ON c.oid = i.inhrelid WHERE c.relname = $1 AND i.inhparent = "
      "'chunks'::regclass",
      {month_partition_name(month)});
  if (!have) return have.error();
  if (PQntuples(have->get()) > 0) return Status::success();
  Result<Res> made = c.query("SELECT " + std::string(kPgMonthPartitionFunction) + "($1::bigint)", {p(stream_id)});
  if (!made) return made.error();
  return Status::success();
}

namespace {

// Whether the store is at this ratebench's version with its machinery in
// place: then opening it changes nothing, and a role that may only read
// (or only add) opens it as well as the owner.
Result<bool> current(Conn& c) {
  std::string functions = "true";
  for (const PgFunction& f : pg_owner_functions())
    functions += " AND to_regprocedure('" + std::string(f.name) + "(" + f.args + ")') IS NOT NULL";
  Result<Res> has = c.query("SELECT to_regclass('ratebench_schema') IS NOT NULL, " + functions);
  if (!has) return has.error();
  if (std::string(PQgetvalue(has->get(), 0, 0)) != "t") return false;
  Result<Res> v = c.query("SELECT max(version) FROM ratebench_schema");
  if (!v) return v.error();
  if (PQgetisnull(v->get(), 0, 0)) return false;
  const int version = static_cast<int>(i64(v->get(), 0, 0));
  if (version > kPgSchemaVersion) {
    return Error::bad_input(c.display() + ": lab store schema version " + std::to_string(version) +
                            " is newer than this ratebench (" + std::to_string(kPgSchemaVersion) +
                            "): upgrade ratebench");
  }
  return version == kPgSchemaVersion && std::string(PQgetvalue(has->get(), 0, 1)) == "t";
}

}  // namespace

Status migrate(Conn& c) {
  Result<bool> up_to_date = current(c);
  if (!up_to_date) return up_to_date.error();
  if (*up_to_date) return Status::success();
  const std::string lock = std::to_string(kPgMigrationLock);
  if (Status s = c.exec("SELECT pg_advisory_lock(" + lock + ")"); !s) return s;
  auto unlock = [&](Status s) {
    (void)c.exec("SELECT pg_advisory_unlock(" + lock + ")");
    if (!s && s.error().message.find("permission denied") != std::string::npos) {
      // The owner's to do, not a grant to add: this hint instead of the roles' one.
      std::string m = s.error().message;
      if (size_t at = m.find(kRolesHint); at != std::string::npos)
        m.erase(at, std::char_traits<char>::length(kRolesHint));
      return Status(Error::bad_input(m + " (the lab store's schema is created and migrated by its owner: run "
                                         "ratebench db sync once as the owner; docs/schema.md, Roles)"));
    }
    return s;
  };
  // Another bench may have migrated while this one waited: the machinery's
  // ALTER and triggers lock tables that bench may already be syncing into.
  if (Result<bool> now = current(c); !now || *now) return unlock(now ? Status::success() : Status(now.error()));
  if (Status s = c.exec("CREATE TABLE IF NOT EXISTS ratebench_schema (version INTEGER NOT NULL)"); !s) return unlock(s);
  Result<Res> v = c.query("SELECT max(version) FROM ratebench_schema");
  if (!v) return unlock(v.error());
  int version = 0;
  if (PQgetisnull(v->get(), 0, 0)) {
    if (Status s = c.exec("INSERT INTO ratebench_schema VALUES (0)"); !s) return unlock(s);
  } else {
    version = static_cast<int>(i64(v->get(), 0, 0));
  }
  if (version > kPgSchemaVersion) {
    return unlock(Error::bad_input(c.display() + ": lab store schema version " + std::to_string(version) +
                                   " is newer than this ratebench (" + std::to_string(kPgSchemaVersion) +
                                   "): upgrade ratebench"));
  }
  for (int i = version; i < kPgSchemaVersion; ++i) {
    // Version 1 is the schema at kBaseVersion; each later one a shared step.
    const std::string step =
        i == 0 ? render_schema(Dialect::postgres) : render_step(kSteps[static_cast<size_t>(i - 1)], Dialect::postgres);
    const std::string sql =
        std::string("BEGIN;") + step + "UPDATE ratebench_schema SET version = " + std::to_string(i + 1) + "; COMMIT;";
    if (Status s = c.exec(sql); !s) {
      (void)c.exec("ROLLBACK");
      return unlock(Error::fault(c.display() + ": lab store migration to version " + std::to_string(i + 1) +
                                 " failed: " + s.error().message));
    }
  }
  Result<Res> schema = c.query("SELECT quote_ident(current_schema())");
  if (!schema) return unlock(schema.error());
  if (Status s = c.exec(owner_functions_sql(PQgetvalue(schema->get(), 0, 0))); !s) return unlock(s);
  return unlock(Status::success());
}

}  // namespace ratebench::db::pg
