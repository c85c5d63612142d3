#pragma once
// Reading YAML that people wrote: every accessor either returns the value or
// an error that reads "file:line:column: message" (yaml-cpp counts from 0;
// these messages count from 1, as editors do). Unknown keys are errors too:
// a misspelt limit must never be silently ignored.

#include <yaml-cpp/yaml.h>

#include <initializer_list>
#include <optional>
#include <string>

#include "ratebench/config/quantity.h"
#include "ratebench/core/result.h"

namespace ratebench::config {

class Fields {
 public:
  // Parses a whole file's text; a syntax error names `name`, line and column.
  static Result<YAML::Node> load_text(const std::string& text, const std::string& name);

  Fields(std::string file, YAML::Node node) : file_(std::move(file)), node_(std::move(node)) {}

  const YAML::Node& node() const { return node_; }
  const std::string& file() const { return file_; }
  std::string where(const YAML::Node& n) const;  // "file:line:column"
  std::string where() const { return where(node_); }
  Error error(const YAML::Node& n, const std::string& message) const;
  Error error(const std::string& message) const { return error(node_, message); }

  bool has(const char* key) const { return node_.IsMap() && node_[key].IsDefined(); }
  Fields child(const char* key) const { return {file_, node_[key]}; }
  Fields child(const YAML::Node& n) const { return {file_, n}; }

  // The node must be a map whose keys are all in `allowed`.
  Status expect_map(std::initializer_list<const char*> allowed) const;

  Result<std::string> text(const char* key) const;
  Result<std::string> text_or(const char* key, const std::string& fallback) const;
  Result<double> number(const char* key) const;
  Result<double> number_or(const char* key, double fallback) const;
  Result<int> integer(const char* key) const;
  Result<int> integer_or(const char* key, int fallback) const;
  Result<bool> boolean_or(const char* key, bool fallback) const;
  // "90 deg" etc., converted to the dimension's internal unit.
  Result<double> quantity(const char* key, Dimension d) const;
  Result<double> quantity_or(const char* key, Dimension d, double fallback) const;
  // The same for a scalar node (list items).
  Result<double> quantity_of(const YAML::Node& n, Dimension d) const;

 private:
  std::string file_;
  YAML::Node node_;
};

}  // namespace ratebench::config
