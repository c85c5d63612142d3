# db: the trial store (docs/schema.md): the embedded SQLite backend and the
# lab's PostgreSQL backend (libpq, Debian's libpq-dev), with db sync between.
# libcrypto (OpenSSL) hashes the procedure text kept with each run and draws UUIDs.
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto GLOBAL)
ratebench_module(db src/store.cc src/schema.cc src/sqlite_backend.cc src/pg_conn.cc src/pg_backend.cc src/sync.cc src/transfer.cc)
target_link_libraries(ratebench_db PUBLIC ratebench::core ratebench::log
  PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json OpenSSL::Crypto PkgConfig::LIBPQ)
