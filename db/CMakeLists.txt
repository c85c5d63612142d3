# db: the SQLite trial store (docs/schema.md).
# libcrypto (OpenSSL) hashes the procedure text kept with each run.
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto GLOBAL)
ratebench_module(db src/store.cc src/transfer.cc)
target_link_libraries(ratebench_db PUBLIC ratebench::core ratebench::log
  PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json OpenSSL::Crypto)
