# procedures: procedure format, validation, dry run and runner.
ratebench_module(procedures)
target_link_libraries(ratebench_procedures INTERFACE ratebench::estimation ratebench::drivers ratebench::db)
