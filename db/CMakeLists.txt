# db: the SQLite trial store (see docs/schema.md once it lands).
ratebench_module(db)
target_link_libraries(ratebench_db INTERFACE ratebench::core ratebench::log)
