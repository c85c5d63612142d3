#pragma once
// SHA-256 (FIPS 180-4) of a string, as lowercase hex: the hash that
// identifies a procedure's text in the runs table.

#include <string>

namespace ratebench::db {

std::string sha256_hex(const std::string& data);

}  // namespace ratebench::db
