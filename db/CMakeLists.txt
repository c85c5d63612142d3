# db: the SQLite trial store (docs/schema.md).
ratebench_module(db src/sha256.cc src/store.cc src/transfer.cc)
target_link_libraries(ratebench_db PUBLIC ratebench::core ratebench::log PRIVATE SQLite::SQLite3 nlohmann_json::nlohmann_json)
