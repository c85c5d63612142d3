#include "ratebench/config/yaml_fields.h"

#include <fast_float/fast_float.h>

#include <cmath>
#include <vector>

namespace ratebench::config {

namespace {
std::string at(const std::string& file, const YAML::Mark& m) {
  if (m.is_null()) return file;
  return file + ":" + std::to_string(m.line + 1) + ":" + std::to_string(m.column + 1);
}
// Every map's keys are scalars, each once: yaml-cpp keeps a repeated key
// and answers lookups with the first, so a second `max_rate:` would be
// silently ignored.
Status check_keys(const YAML::Node& n, const std::string& file) {
  if (n.IsMap()) {
    std::vector<std::pair<std::string, YAML::Mark>> seen;
    for (const auto& kv : n) {
      if (!kv.first.IsScalar()) return Error::bad_input(at(file, kv.first.Mark()) + ": a key must be a plain name");
      for (const auto& [key, mark] : seen) {
        if (key == kv.first.Scalar()) {
          return Error::bad_input(at(file, kv.first.Mark()) + ": key \"" + key + "\" appears twice (first at line " +
                                  std::to_string(mark.line + 1) + ")");
        }
      }
      seen.emplace_back(kv.first.Scalar(), kv.first.Mark());
      RB_CHECK(check_keys(kv.second, file));
    }
  } else if (n.IsSequence()) {
    for (const auto& item : n) RB_CHECK(check_keys(item, file));
  }
  return Status::success();
}
}  // namespace

Result<YAML::Node> Fields::load_text(const std::string& text, const std::string& name) {
  try {
    YAML::Node n = YAML::Load(text);
    if (!n.IsMap()) return Error::bad_input(name + ":1:1: expected a YAML map of keys and values");
    RB_CHECK(check_keys(n, name));
    return n;
  } catch (const YAML::Exception& e) {
    return Error::bad_input(at(name, e.mark) + ": " + e.msg);
  }
}

std::string Fields::where(const YAML::Node& n) const {
  return n.IsDefined() ? at(file_, n.Mark()) : at(file_, node_.Mark());
}

Error Fields::error(const YAML::Node& n, const std::string& message) const {
  return Error::bad_input(where(n) + ": " + message);
}

Status Fields::expect_map(std::initializer_list<const char*> allowed) const {
  if (!node_.IsMap()) return error("expected a map of keys and values");
  for (const auto& kv : node_) {
    const std::string key = kv.first.as<std::string>();
    bool ok = false;
    for (const char* a : allowed) ok = ok || key == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      return error(kv.first, "unknown key \"" + key + "\" (expected one of: " + list + ")");
    }
  }
  return Status::success();
}

Result<std::string> Fields::text(const char* key) const {
  const YAML::Node n = node_[key];
  if (!n.IsDefined()) return error(std::string("missing \"") + key + "\"");
  if (!n.IsScalar()) return error(n, std::string("\"") + key + "\" must be a single value");
  return n.Scalar();
}

Result<std::string> Fields::text_or(const char* key, const std::string& fallback) const {
  return has(key) ? text(key) : Result<std::string>(fallback);
}

Result<double> Fields::number(const char* key) const {
  Result<std::string> t = text(key);
  if (!t) return t.error();
  double v = 0.0;
  const auto r = fast_float::from_chars(t->data(), t->data() + t->size(), v);
  if (r.ec != std::errc() || r.ptr != t->data() + t->size() || !std::isfinite(v)) {
    return error(node_[key], std::string("\"") + key + "\" must be a number, not \"" + *t + "\"");
  }
  return v;
}

Result<double> Fields::number_or(const char* key, double fallback) const {
  return has(key) ? number(key) : Result<double>(fallback);
}

Result<int> Fields::integer(const char* key) const {
  Result<double> v = number(key);
  if (!v) return v.error();
  if (*v != std::floor(*v) || std::abs(*v) > 2e9) {
    return error(node_[key], std::string("\"") + key + "\" must be a whole number");
  }
  return static_cast<int>(*v);
}

Result<int> Fields::integer_or(const char* key, int fallback) const {
  return has(key) ? integer(key) : Result<int>(fallback);
}

Result<bool> Fields::boolean_or(const char* key, bool fallback) const {
  if (!has(key)) return fallback;
  Result<std::string> t = text(key);
  if (!t) return t.error();
  if (*t == "true" || *t == "yes" || *t == "on") return true;
  if (*t == "false" || *t == "no" || *t == "off") return false;
  return error(node_[key], std::string("\"") + key + "\" must be true or false");
}

Result<double> Fields::quantity_of(const YAML::Node& n, Dimension d) const {
  if (!n.IsScalar()) return error(n, std::string("expected ") + dimension_name(d));
  Result<double> v = parse_quantity(n.Scalar(), d);
  if (!v) return error(n, v.error().message);
  return v;
}

Result<double> Fields::quantity(const char* key, Dimension d) const {
  const YAML::Node n = node_[key];
  if (!n.IsDefined()) return error(std::string("missing \"") + key + "\" (" + dimension_name(d) + ")");
  Result<double> v = quantity_of(n, d);
  if (!v) return Error::bad_input(v.error().message + " (in \"" + key + "\")");
  return v;
}

Result<double> Fields::quantity_or(const char* key, Dimension d, double fallback) const {
  return has(key) ? quantity(key, d) : Result<double>(fallback);
}

}  // namespace ratebench::config
