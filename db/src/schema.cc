// The schema, once (schema.h), and the two dialects it is written in. Every
// difference between SQLite and PostgreSQL is in this file's dialect
// functions (type_sql, render_table, the partitions), so that a change to
// the schema is made once and holds for both.
#include "schema.h"

#include <cstdio>

namespace ratebench::db {

const std::vector<TableDef>& tables() {
  using T = Type;
  using M = TableDef::Month;
  // Column order is the SQLite store's (columns a step added come last).
  static const std::vector<TableDef> t = {
      {"benches",
       {{"id", T::id},
        {"name", T::text, "NOT NULL UNIQUE"},
        {"bench_file", T::text, "NOT NULL DEFAULT ''"},
        {"created_utc", T::text, "NOT NULL"}}},
      {"imus", {{"id", T::id}, {"serial", T::text, "NOT NULL UNIQUE"}, {"model", T::text, "NOT NULL DEFAULT ''"}}},
      {"runs",
       {{"id", T::id},
        {"bench_id", T::ref, "REFERENCES benches(id)"},
        {"imu_id", T::ref, "REFERENCES imus(id)"},
        {"procedure_name", T::text, "NOT NULL"},
        {"procedure_text", T::text, "NOT NULL DEFAULT ''"},
        {"procedure_sha256", T::text, "NOT NULL DEFAULT ''"},
        {"bench_file", T::text, "NOT NULL DEFAULT ''"},
        {"software_version", T::text, "NOT NULL DEFAULT ''"},
        {"operator", T::text, "NOT NULL DEFAULT ''"},
        {"started_utc", T::text, "NOT NULL"},
        {"ended_utc", T::text},
        {"outcome", T::text,
         "NOT NULL DEFAULT 'running' CHECK (outcome IN ('running', 'pass', 'fail', 'aborted', 'error', 'complete'))"},
        {"abort_reason", T::text, "NOT NULL DEFAULT ''"},
        {"writer_pid", T::int64, "NOT NULL"},
        {"writer_host", T::text, "NOT NULL"},
        {"uuid", T::uuid}},
       nullptr,
       true},
      {"instruments",
       {{"id", T::id},
        {"bench_id", T::ref, "NOT NULL REFERENCES benches(id)"},
        {"role", T::text, "NOT NULL"},
        {"model", T::text, "NOT NULL DEFAULT ''"},
        {"serial", T::text, "NOT NULL DEFAULT ''"},
        {"firmware", T::text, "NOT NULL DEFAULT ''"},
        {"run_id", T::ref, "REFERENCES runs(id)"},
        {"source", T::text, "NOT NULL DEFAULT 'device' CHECK (source IN ('device', 'bench file'))"}},
       "run_id",
       true},
      {"trials",
       {{"id", T::id},
        {"run_id", T::ref, "NOT NULL REFERENCES runs(id)"},
        {"imu_id", T::ref, "NOT NULL REFERENCES imus(id)"},
        {"seq", T::int32, "NOT NULL"},
        {"power_on_utc", T::text, "NOT NULL"},
        {"off_before_s", T::real},
        {"warmup_s", T::real},
        {"temp_c", T::real},
        {"state", T::text, "NOT NULL DEFAULT 'recording' CHECK (state IN ('recording', 'complete', 'aborted'))"},
        {"source", T::text, "NOT NULL DEFAULT ''"},
        {"header_json", T::text, "NOT NULL DEFAULT '{}'"},
        {"simulated", T::int32, "NOT NULL DEFAULT 0"},
        {"uuid", T::uuid}},
       "run_id",
       true},
      {"steps",
       {{"id", T::id},
        {"run_id", T::ref, "NOT NULL REFERENCES runs(id)"},
        {"trial_id", T::ref, "REFERENCES trials(id)"},
        {"seq", T::int32, "NOT NULL"},
        {"name", T::text, "NOT NULL"},
        {"kind", T::text, "NOT NULL"},
        {"started_utc", T::text, "NOT NULL"},
        {"ended_utc", T::text},
        {"outcome", T::text, "NOT NULL DEFAULT 'running'"},
        {"detail_json", T::text, "NOT NULL DEFAULT ''"}},
       "run_id",
       true},
      {"streams",
       {{"id", T::id},
        {"trial_id", T::ref, "NOT NULL REFERENCES trials(id)"},
        {"kind", T::text, "NOT NULL CHECK (kind IN ('imu', 'level', 'table', 'log'))"},
        {"columns", T::text, "NOT NULL"},
        {"rate_hz", T::real, "NOT NULL"}},
       "trial_id",
       true,
       nullptr,
       nullptr,
       M::column},
      {"stream_labels",
       {{"stream_id", T::ref, "NOT NULL REFERENCES streams(id)"},
        {"idx", T::int32, "NOT NULL"},
        {"label", T::text, "NOT NULL"}},
       nullptr,
       false,
       nullptr,
       "stream_id, idx"},
      {"chunks",
       {{"id", T::id},
        {"stream_id", T::ref, "NOT NULL REFERENCES streams(id)"},
        {"seq", T::int64, "NOT NULL"},
        {"t0_s", T::real, "NOT NULL"},
        {"t1_s", T::real, "NOT NULL"},
        {"n", T::int64, "NOT NULL"},
        {"data", T::blob, "NOT NULL", true},
        {"sums", T::blob, "NOT NULL"}},
       nullptr,
       false,
       "stream_id, seq",
       nullptr,
       M::partitioned},
      {"measurements",
       {{"id", T::id},
        {"trial_id", T::ref, "NOT NULL REFERENCES trials(id)"},
        {"step_id", T::ref, "REFERENCES steps(id)"},
        {"name", T::text, "NOT NULL"},
        {"value", T::real, "CHECK (value IS NOT NULL OR verdict = 'FAIL' OR upper_bound IS NOT NULL)"},
        {"unit", T::text, "NOT NULL DEFAULT ''"},
        {"sigma", T::real},
        {"lo", T::real},
        {"hi", T::real},
        {"verdict", T::text,
         "NOT NULL DEFAULT 'INFO' CHECK (verdict IN ('PASS', 'MARGINAL', 'FAIL', 'INFO', 'UNRESOLVED'))"},
        {"estimator", T::text, "NOT NULL DEFAULT ''"},
        {"estimator_version", T::text, "NOT NULL DEFAULT ''"},
        {"created_utc", T::text, "NOT NULL"},
        {"reason", T::text, "NOT NULL DEFAULT ''"},
        {"upper_bound", T::real}},
       "trial_id",
       true},
      {"events",
       {{"id", T::id},
        {"run_id", T::ref, "REFERENCES runs(id)"},
        {"trial_id", T::ref, "REFERENCES trials(id)"},
        {"t_utc", T::text, "NOT NULL"},
        {"kind", T::text, "NOT NULL"},
        {"message", T::text, "NOT NULL"}},
       "run_id",
       true},
  };
  return t;
}

const std::vector<IndexDef>& indexes() {
  static const std::vector<IndexDef> i = {
      {"trials_imu", "trials", "imu_id, power_on_utc"},
      {"measurements_trial", "measurements", "trial_id, name"},
      {"runs_uuid", "runs", "uuid", true},
      {"trials_uuid", "trials", "uuid", true},
  };
  return i;
}

// ---- The dialects: every difference between them is below. ----

std::string type_sql(Type t, Dialect d) {
  const bool pg = d == Dialect::postgres;
  switch (t) {
    case Type::id:
      return pg ? "BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY" : "INTEGER PRIMARY KEY";
    case Type::ref:
    case Type::int64:
      return pg ? "BIGINT" : "INTEGER";  // SQLite's INTEGER is 8 bytes
    case Type::int32:
      return "INTEGER";
    case Type::real:
      return pg ? "DOUBLE PRECISION" : "REAL";  // SQLite's REAL is 8 bytes
    case Type::text:
      return "TEXT";
    case Type::blob:
      return pg ? "BYTEA" : "BLOB";
    case Type::uuid:
      // SQLite's came in a step that gave the existing rows theirs (ALTER
      // TABLE ADD COLUMN needs a default); PostgreSQL's is native.
      return pg ? "UUID NOT NULL" : "TEXT NOT NULL DEFAULT ''";
  }
  return "";
}

namespace {

std::string column_sql(const ColumnDef& c, const TableDef& t, Dialect d) {
  std::string s = std::string(c.name) + " " + type_sql(c.type, d);
  std::string k = c.constraints;
  // The lab store keys the row by its parent: the parent must be there.
  if (d == Dialect::postgres && t.merge_parent && std::string(c.name) == t.merge_parent &&
      k.find("NOT NULL") == std::string::npos)
    k = "NOT NULL " + k;
  if (!k.empty()) s += " " + k;
  return s;
}

std::string render_table(const TableDef& t, Dialect d) {
  const bool pg = d == Dialect::postgres;
  // On PostgreSQL a partitioned table's key must hold the partition key: the
  // natural key and the month are its primary key, with no id of its own.
  const bool partitioned = pg && t.month == TableDef::Month::partitioned;
  std::vector<std::string> parts;
  for (const ColumnDef& c : t.columns) {
    if (partitioned && c.type == Type::id) continue;
    parts.push_back(column_sql(c, t, d));
    if (pg && c.type == Type::id && t.local_id) parts.push_back("local_id BIGINT NOT NULL");  // the bench's id
  }
  if (pg && t.month != TableDef::Month::none) parts.push_back("month DATE NOT NULL");  // of the trial's power-on
  if (t.primary_key) parts.push_back(std::string("PRIMARY KEY (") + t.primary_key + ")");
  if (t.natural_key)
    parts.push_back(partitioned ? std::string("PRIMARY KEY (") + t.natural_key + ", month)"
                                : std::string("UNIQUE (") + t.natural_key + ")");
  if (pg && t.merge_parent) parts.push_back(std::string("UNIQUE (") + t.merge_parent + ", local_id)");
  std::string s = std::string("CREATE TABLE ") + t.name + " (\n";
  for (size_t i = 0; i < parts.size(); ++i) s += "  " + parts[i] + (i + 1 < parts.size() ? ",\n" : "\n");
  s += ")";
  if (partitioned) s += " PARTITION BY RANGE (month)";
  s += ";\n";
  if (pg) {
    // Doubles do not compress: stored out of line as they are.
    for (const ColumnDef& c : t.columns)
      if (c.incompressible)
        s += std::string("ALTER TABLE ") + t.name + " ALTER COLUMN " + c.name + " SET STORAGE EXTERNAL;\n";
  }
  // Rows of a month with no partition yet (db sync creates one per month).
  if (partitioned) s += std::string("CREATE TABLE ") + t.name + "_default PARTITION OF " + t.name + " DEFAULT;\n";
  return s;
}

}  // namespace

std::string render_schema(Dialect d) {
  std::string s;
  for (const TableDef& t : tables()) s += render_table(t, d);
  for (const IndexDef& i : indexes())
    s += std::string("CREATE ") + (i.unique ? "UNIQUE " : "") + "INDEX " + i.name + " ON " + i.table + "(" + i.columns +
         ");\n";
  return s;
}

std::string render_step(const std::string& sql, Dialect d) {
  static const std::pair<const char*, Type> kTokens[] = {
      {"{id}", Type::id},     {"{ref}", Type::ref},   {"{int32}", Type::int32}, {"{int64}", Type::int64},
      {"{real}", Type::real}, {"{text}", Type::text}, {"{blob}", Type::blob},   {"{uuid}", Type::uuid},
  };
  std::string out;
  for (size_t i = 0; i < sql.size();) {
    bool replaced = false;
    for (const auto& [token, type] : kTokens) {
      if (sql.compare(i, std::char_traits<char>::length(token), token) == 0) {
        out += type_sql(type, d);
        i += std::char_traits<char>::length(token);
        replaced = true;
        break;
      }
    }
    if (!replaced) out += sql[i++];
  }
  return out;
}

std::string month_partition_name(const std::string& month) {
  int y = 0, m = 0;
  std::sscanf(month.c_str(), "%4d-%2d", &y, &m);
  char name[48];
  std::snprintf(name, sizeof name, "chunks_y%04dm%02d", y, m);
  return name;
}

namespace {

// Every owner function runs with the store's schema, then pg_temp, on its
// path: a login's temporary table of the same name cannot stand in for one
// of the store's (pg_temp first, the default, would let it).
constexpr const char* kPath = "SET search_path = {schema}, pg_temp";

// Whether run RUN (an expression) is still running and this login's: the
// only runs a bench adds to or completes. A lookup by id (a set of open
// runs would be a scan of every run, for every row).
std::string open_run(const std::string& run) {
  return "EXISTS (SELECT 1 FROM runs r WHERE r.id = " + run +
         " AND r.outcome = 'running' AND r.lab_login = session_user)";
}

std::string month_partition_body() {
  // A bench role may not create a partition of a table it does not own; the
  // function runs as its owner, and only for a stream of a run the login has
  // open (a login cannot make partitions for months it has no samples of),
  // of a month from ten years back to next month (a later one is a bench
  // clock's error, an earlier one the owner's to make: bad input, and the run
  // waits in the bench's store; a login cannot make hundreds). The month is
  // made on its own and attached, which locks chunks only against another
  // attach (SHARE UPDATE EXCLUSIVE), never against reading or inserting
  // (chunks has no foreign key, whose check would lock streams); two benches
  // making one month take turns on that lock. Only the owner has rights on
  // the partition itself: rows reach it through chunks and its triggers,
  // also once the owner has detached it to archive.
  return std::string("RETURNS void LANGUAGE plpgsql SECURITY DEFINER ") + kPath +
         " AS $f$\n"
         "DECLARE first_day date; part text;\n"
         "BEGIN\n"
         "  SELECT s.month INTO first_day FROM streams s JOIN trials t ON t.id = s.trial_id WHERE s.id = stream AND " +
         open_run("t.run_id") +
         ";\n"
         "  IF first_day IS NULL THEN\n"
         "    RAISE EXCEPTION 'stream % is not of a run this login has open', stream USING ERRCODE = "
         "'insufficient_privilege';\n"
         "  END IF;\n"
         "  IF first_day <> pg_catalog.date_trunc('month', first_day::timestamp)::date OR first_day < "
         "(pg_catalog.date_trunc('month', pg_catalog.now()) - interval '10 years')::date OR first_day > "
         "(pg_catalog.date_trunc('month', pg_catalog.now()) + interval '1 month')::date THEN\n"
         "    RAISE EXCEPTION 'a trial of power-on month % (a bench makes the months of the last ten years to next "
         "month; is the bench''s clock right? an older month''s partition is the owner''s to make, docs/schema.md)', "
         "pg_catalog.to_char(first_day::timestamp, 'YYYY-MM') USING ERRCODE = '" +
         std::string(kPgBadDataState) +
         "';\n"
         "  END IF;\n"
         "  part := 'chunks_y' || pg_catalog.to_char(first_day::timestamp, 'YYYY') || 'm' || "
         "pg_catalog.to_char(first_day::timestamp, 'MM');\n"
         "  IF pg_catalog.to_regclass(part) IS NULL THEN\n"
         "    LOCK TABLE chunks IN SHARE UPDATE EXCLUSIVE MODE;\n"
         "    IF pg_catalog.to_regclass(part) IS NULL THEN\n"
         "      EXECUTE pg_catalog.format('CREATE TABLE %I (LIKE chunks INCLUDING DEFAULTS INCLUDING STORAGE)', "
         "part);\n"
         "      PERFORM ratebench_owner_only(part);\n"
         "      EXECUTE pg_catalog.format('ALTER TABLE chunks ATTACH PARTITION %I FOR VALUES FROM (%L) TO (%L)', part, "
         "first_day, (first_day + interval '1 month')::date);\n"
         "    END IF;\n"
         "  END IF;\n"
         "  IF NOT EXISTS (SELECT 1 FROM pg_catalog.pg_inherits i WHERE i.inhrelid = pg_catalog.to_regclass(part) AND "
         "i.inhparent = 'chunks'::regclass) THEN\n"
         "    RAISE EXCEPTION 'month % of the lab store is detached (archived): its owner attaches it again to take "
         "this trial', pg_catalog.to_char(first_day::timestamp, 'YYYY-MM') USING ERRCODE = '" +
         std::string(kPgBadDataState) +
         "';\n"
         "  END IF;\n"
         "END $f$";
}

// Whether run RUN is this login's, running or not (results an analysis adds later).
std::string own_run(const std::string& run) {
  return "EXISTS (SELECT 1 FROM runs r WHERE r.id = " + run + " AND r.lab_login = session_user)";
}

// An UPDATE that runs as the owner (positional parameters: a column of the
// same name would shadow a named one).
std::string forward_only(const std::string& update) {
  return std::string("RETURNS void LANGUAGE sql SECURITY DEFINER ") + kPath + " AS $f$ " + update + " $f$";
}

// Before a row under runs is inserted: its run is open and this login's.
// TG_ARGV[0] says how the row reaches its run (run_id, a trial, a stream).
std::string check_open_body() {
  return std::string("RETURNS trigger LANGUAGE plpgsql ") + kPath +
         " AS $f$\n"
         "DECLARE run bigint; stream_month date;\n"
         "BEGIN\n"
         "  IF TG_ARGV[0] = 'bench' THEN\n"
         "    IF NEW.bench_id IS NOT NULL AND NOT EXISTS (SELECT 1 FROM benches b WHERE b.id = NEW.bench_id AND "
         "b.lab_login = session_user) THEN\n"
         "      RAISE EXCEPTION 'a run of bench % refused: a bench row is its login''s alone', NEW.bench_id USING "
         "ERRCODE = 'insufficient_privilege';\n"
         "    END IF;\n"
         "    RETURN NEW;\n"
         "  END IF;\n"
         "  IF TG_ARGV[0] = 'trial' THEN\n"
         "    SELECT t.run_id INTO run FROM trials t WHERE t.id = NEW.trial_id;\n"
         "    IF TG_TABLE_NAME = 'measurements' THEN\n"
         "      IF NEW.step_id IS NOT NULL AND NOT EXISTS (SELECT 1 FROM steps x WHERE x.id = NEW.step_id AND "
         "x.run_id = run) THEN\n"
         "        RAISE EXCEPTION 'a measurement refused: its step is not of its trial''s run' USING ERRCODE = "
         "'insufficient_privilege';\n"
         "      END IF;\n"
         "    END IF;\n"
         "  ELSIF TG_ARGV[0] = 'stream' THEN\n"
         "    SELECT t.run_id, s.month INTO run, stream_month FROM streams s JOIN trials t ON t.id = s.trial_id "
         "WHERE s.id = NEW.stream_id;\n"
         "    -- a chunk lies in its stream's month (readers find it there); no other row has a month\n"
         "    IF TG_TABLE_NAME = 'chunks' THEN\n"
         "      IF NEW.month IS DISTINCT FROM stream_month THEN\n"
         "        RAISE EXCEPTION 'a chunk of stream % refused: not of its stream''s month', NEW.stream_id;\n"
         "      END IF;\n"
         "    END IF;\n"
         "  ELSE\n"
         "    run := NEW.run_id;\n"
         "    -- what a row of a run points at is of the same run (or this login's bench)\n"
         "    IF TG_TABLE_NAME IN ('steps', 'events') THEN\n"
         "      IF NEW.trial_id IS NOT NULL AND NOT EXISTS (SELECT 1 FROM trials x WHERE x.id = NEW.trial_id AND "
         "x.run_id = run) THEN\n"
         "        RAISE EXCEPTION 'a row of % refused: its trial is not of its run', TG_TABLE_NAME USING ERRCODE = "
         "'insufficient_privilege';\n"
         "      END IF;\n"
         "    ELSIF TG_TABLE_NAME = 'instruments' THEN\n"
         "      IF NOT EXISTS (SELECT 1 FROM benches b WHERE b.id = NEW.bench_id AND b.lab_login = session_user) THEN\n"
         "        RAISE EXCEPTION 'an instrument refused: its bench is not this login''s' USING ERRCODE = "
         "'insufficient_privilege';\n"
         "      END IF;\n"
         "    END IF;\n"
         "  END IF;\n"
         "  IF run IS NULL OR NOT (CASE WHEN TG_ARGV[1] = 'finished too' THEN " +
         own_run("run") + " ELSE " + open_run("run") +
         " END) THEN\n"
         "    RAISE EXCEPTION 'a row of % for run % refused: only the login that delivered a run adds to it, "
         "and only results once it has ended', TG_TABLE_NAME, run USING ERRCODE = 'insufficient_privilege';\n"
         "  END IF;\n"
         "  RETURN NEW;\n"
         "END $f$";
}

std::string in_open_run(const std::string& update) { return update + " AND " + open_run("run_id"); }

}  // namespace

const std::vector<PgFunction>& pg_owner_functions() {
  static const std::vector<PgFunction> f = {
      {kPgMonthPartitionFunction, "bigint", "stream bigint", month_partition_body()},
      // A running run ends once: its end, outcome and reason, never again.
      {"ratebench_end_run", "bigint, text, text, text", "bigint, text, text, text",
       forward_only("UPDATE runs SET ended_utc = $2, outcome = $3, abort_reason = $4 "
                    "WHERE id = $1 AND outcome = 'running' AND $3 <> 'running' AND lab_login = session_user")},
      // A recording trial takes its final state once (complete or aborted).
      {"ratebench_end_trial", "bigint, text", "bigint, text",
       forward_only(in_open_run("UPDATE trials SET state = $2 WHERE id = $1 AND state = 'recording' AND "
                                "$2 <> 'recording'"))},
      // An open step takes its end, outcome and detail once.
      {"ratebench_end_step", "bigint, text, text, text", "bigint, text, text, text",
       forward_only(in_open_run("UPDATE steps SET ended_utc = $2, outcome = $3, detail_json = $4 "
                                "WHERE id = $1 AND ended_utc IS NULL AND $2 IS NOT NULL"))},
      // An instrument named by the bench file takes, once, what the unit
      // itself said at power-on.
      {"ratebench_identify_instrument", "bigint, text, text, text", "bigint, text, text, text",
       forward_only(in_open_run("UPDATE instruments SET model = $2, serial = $3, firmware = $4, source = 'device' "
                                "WHERE id = $1 AND source = 'bench file'"))},
      // A run the lab store had before it recorded logins becomes its
      // bench's login's (the bench's login as the upgrade found it from its
      // runs, or as the owner set it), open again: the release before ended
      // a run on its first sync, and a cut one left its samples short.
      {"ratebench_claim_run", "bigint", "bigint",
       forward_only("UPDATE runs SET lab_login = session_user, outcome = 'running', ended_utc = NULL, "
                    "abort_reason = '' WHERE id = $1 AND lab_login IS NULL AND EXISTS (SELECT 1 FROM benches b "
                    "WHERE b.id = runs.bench_id AND b.lab_login = session_user)")},
      // An IMU first seen without a model takes the first model given.
      {"ratebench_name_imu", "bigint, text", "bigint, text",
       forward_only("UPDATE imus SET model = $2 WHERE id = $1 AND model = '' AND $2 <> ''")},
      // Not granted to anyone: the triggers' (a trigger runs its function
      // whoever inserts).
      {"ratebench_stamp_login", "", "",
       std::string("RETURNS trigger LANGUAGE plpgsql ") + kPath +
           " AS $f$ BEGIN NEW.lab_login := session_user; RETURN NEW; END $f$",
       false},
      {"ratebench_check_open", "", "", check_open_body(), false},
      // Every right on a table taken from all but the owner (a partition:
      // rows reach it through chunks, whose rights and triggers hold).
      {"ratebench_owner_only", "text", "part text",
       std::string("RETURNS void LANGUAGE plpgsql SECURITY DEFINER ") + kPath +
           " AS $f$ DECLARE g record; BEGIN\n"
           "  EXECUTE pg_catalog.format('REVOKE ALL ON %I FROM PUBLIC', part);\n"
           "  FOR g IN SELECT DISTINCT grantee FROM information_schema.role_table_grants WHERE table_name = part AND "
           "grantee <> current_user AND grantee <> 'PUBLIC' LOOP\n"
           "    EXECUTE pg_catalog.format('REVOKE ALL ON %I FROM %I', part, g.grantee);\n"
           "  END LOOP;\n"
           "END $f$",
       false},
      // Every row takes an id its table's sequence gave this session: the
      // default's (the sequence's last value here), or else the next one,
      // whatever id it came with. An id chosen ahead by one login would make
      // another's insert fail. The owner's, so a bench needs no rights on
      // the sequences; currval is undefined until this session's first.
      {"ratebench_assign_id", "", "",
       std::string("RETURNS trigger LANGUAGE plpgsql SECURITY DEFINER ") + kPath +
           " AS $f$\n"
           "DECLARE seq text := pg_catalog.pg_get_serial_sequence(pg_catalog.quote_ident(TG_TABLE_SCHEMA) || '.' || "
           "pg_catalog.quote_ident(TG_TABLE_NAME), 'id');\n"
           "BEGIN\n"
           "  BEGIN\n"
           "    IF NEW.id = pg_catalog.currval(seq) THEN RETURN NEW; END IF;\n"
           "  EXCEPTION WHEN object_not_in_prerequisite_state THEN NULL;\n"
           "  END;\n"
           "  NEW.id := pg_catalog.nextval(seq);\n"
           "  RETURN NEW;\n"
           "END $f$",
       false},
  };
  return f;
}

std::string owner_functions_sql(const std::string& schema_ident) {
  // Which login delivered a run: stamped on insert, whatever the row said
  // (runs from before are NULL, for their first login to claim).
  std::string out;
  for (const char* table : {"runs", "benches"})
    out += std::string("ALTER TABLE ") + table + " ADD COLUMN IF NOT EXISTS lab_login text;\nALTER TABLE " + table +
           " ALTER COLUMN lab_login SET DEFAULT session_user;\n";
  // The month partition of the release before took a date; a bench claimed
  // a bench row first come (now the upgrade gives a bench row the one login
  // its runs were delivered by, if they name one).
  out +=
      "DROP FUNCTION IF EXISTS ratebench_month_partition(date);\n"
      "DROP FUNCTION IF EXISTS ratebench_claim_bench(bigint);\n"
      "UPDATE benches b SET lab_login = x.login FROM (SELECT bench_id, min(lab_login) AS login FROM runs WHERE "
      "bench_id IS NOT NULL GROUP BY bench_id HAVING count(DISTINCT lab_login) = 1) x "
      "WHERE b.id = x.bench_id AND b.lab_login IS NULL AND NOT EXISTS (SELECT 1 FROM benches o WHERE o.name = b.name "
      "AND o.lab_login = x.login);\n";
  // A bench's name is its login's: two logins' benches of one name are two
  // rows, so no login can take a name ahead of another.
  out +=
      "ALTER TABLE benches DROP CONSTRAINT IF EXISTS benches_name_key;\n"
      "CREATE UNIQUE INDEX IF NOT EXISTS benches_name_login ON benches (name, lab_login);\n";
  // No foreign key from chunks to streams: attaching a month would check it
  // and lock streams against every bench's insert until the attach ends; the
  // check trigger refuses a chunk of no stream (or of another login's).
  out += "ALTER TABLE chunks DROP CONSTRAINT IF EXISTS chunks_stream_id_fkey;\n";
  // No default partition: a row in it would stop its month's partition from
  // ever being attached. What one holds (a store of the release before)
  // moves to its months' partitions.
  out +=
      "DO $d$ DECLARE m date; part text; BEGIN\n"
      "  IF pg_catalog.to_regclass('chunks_default') IS NULL THEN RETURN; END IF;\n"
      "  ALTER TABLE chunks DETACH PARTITION chunks_default;\n"
      "  FOR m IN SELECT DISTINCT month FROM chunks_default LOOP\n"
      "    part := 'chunks_y' || pg_catalog.to_char(m::timestamp, 'YYYY') || 'm' || pg_catalog.to_char(m::timestamp, "
      "'MM');\n"
      "    IF pg_catalog.to_regclass(part) IS NULL THEN\n"
      "      EXECUTE pg_catalog.format('CREATE TABLE %I (LIKE chunks INCLUDING DEFAULTS INCLUDING STORAGE)', part);\n"
      "      EXECUTE pg_catalog.format('ALTER TABLE chunks ATTACH PARTITION %I FOR VALUES FROM (%L) TO (%L)', part, m, "
      "(m + interval '1 month')::date);\n"
      "    END IF;\n"
      "  END LOOP;\n"
      "  FOR m IN SELECT DISTINCT month FROM chunks_default LOOP\n"
      "    IF NOT EXISTS (SELECT 1 FROM pg_catalog.pg_inherits i JOIN pg_catalog.pg_class c ON c.oid = i.inhrelid "
      "WHERE c.relname = 'chunks_y' || pg_catalog.to_char(m::timestamp, 'YYYY') || 'm' || pg_catalog.to_char("
      "m::timestamp, 'MM') AND i.inhparent = 'chunks'::regclass) THEN\n"
      "      RAISE EXCEPTION 'ratebench: chunks_default holds rows of %, whose partition is detached: attach it, then "
      "run a ratebench command as the owner again', m;\n"
      "    END IF;\n"
      "  END LOOP;\n"
      "  ALTER TABLE chunks DISABLE TRIGGER USER;\n"
      "  INSERT INTO chunks SELECT * FROM chunks_default;\n"
      "  ALTER TABLE chunks ENABLE TRIGGER USER;\n"
      "  DROP TABLE chunks_default;\n"
      "END $d$;\n";
  // Only the owner writes the schema's version or creates in its schema,
  // whatever a lab granted before (a bench's function of a built-in's name,
  // taking the exact types, would run inside the owner's functions).
  out +=
      "DO $d$ DECLARE g record; BEGIN\n"
      "  FOR g IN SELECT DISTINCT grantee FROM information_schema.role_table_grants WHERE table_name = "
      "'ratebench_schema' AND privilege_type <> 'SELECT' AND grantee <> current_user LOOP\n"
      "    EXECUTE pg_catalog.format('REVOKE INSERT, UPDATE, DELETE, TRUNCATE ON ratebench_schema FROM %s', "
      "CASE WHEN g.grantee = 'PUBLIC' THEN 'PUBLIC' ELSE pg_catalog.quote_ident(g.grantee) END);\n"
      "  END LOOP;\n"
      "  BEGIN EXECUTE 'REVOKE CREATE ON SCHEMA ' || pg_catalog.quote_ident(pg_catalog.current_schema()) || "
      "' FROM PUBLIC';\n"
      "  EXCEPTION WHEN insufficient_privilege THEN RAISE WARNING 'ratebench: cannot revoke CREATE on the schema from "
      "PUBLIC: its owner should (docs/schema.md, Roles)'; END;\n"
      "END $d$;\n";
  for (const PgFunction& f : pg_owner_functions()) {
    std::string body = f.body;
    for (size_t at; (at = body.find("{schema}")) != std::string::npos;) body.replace(at, 8, schema_ident);
    out += "CREATE OR REPLACE FUNCTION " + std::string(f.name) + "(" + f.params + ") " + body +
           ";\nREVOKE ALL ON FUNCTION " + f.name + "(" + f.args + ") FROM PUBLIC;\n";
  }
  // Every month's partition the owner's alone (a store of the release before
  // granted benches INSERT on them by default privileges).
  out +=
      "DO $d$ DECLARE p record; BEGIN FOR p IN SELECT c.relname FROM pg_catalog.pg_inherits i JOIN pg_catalog.pg_class "
      "c ON c.oid = i.inhrelid WHERE i.inhparent = 'chunks'::regclass LOOP PERFORM ratebench_owner_only(p.relname); "
      "END LOOP; END $d$;\n";
  for (const char* table : {"runs", "benches"})
    out += std::string("CREATE OR REPLACE TRIGGER ratebench_stamp_login BEFORE INSERT ON ") + table +
           " FOR EACH ROW EXECUTE FUNCTION ratebench_stamp_login();\n";
  for (const TableDef& t : tables())
    for (const ColumnDef& c : t.columns)
      if (c.type == Type::id && t.month != TableDef::Month::partitioned)
        out += std::string("CREATE OR REPLACE TRIGGER ratebench_assign_id BEFORE INSERT ON ") + t.name +
               " FOR EACH ROW EXECUTE FUNCTION ratebench_assign_id();\n";
  // Every table under runs, and how its rows reach their run.
  for (const auto& [table, via] :
       std::vector<std::pair<const char*, const char*>>{{"runs", "bench"},
                                                        {"instruments", "run"},
                                                        {"trials", "run"},
                                                        {"steps", "run"},
                                                        {"events", "run', 'finished too"},
                                                        {"streams", "trial"},
                                                        {"measurements", "trial', 'finished too"},
                                                        {"stream_labels", "stream"},
                                                        {"chunks", "stream"}}) {
    out += std::string("CREATE OR REPLACE TRIGGER ratebench_check_open BEFORE INSERT ON ") + table +
           " FOR EACH ROW EXECUTE FUNCTION ratebench_check_open('" + via + "');\n";
  }
  return out;
}

}  // namespace ratebench::db
