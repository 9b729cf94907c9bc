#include "lander/learn/json_line.hpp"

#include <cmath>
#include <cstdio>

namespace lander::learn {

std::string JsonLine::number(double value) {
  if (!std::isfinite(value)) return "null";
  if (value == 0.0) return "0";  // also -0, which is an artefact of the arithmetic, not information
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", value);
  return buf;
}

std::string JsonLine::quote(std::string_view text) {
  std::string out = "\"";
  for (char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

void JsonLine::key(std::string_view k) {
  if (body_.size() > 1) body_ += ",";
  body_ += quote(k);
  body_ += ":";
}

JsonLine& JsonLine::add(std::string_view k, double value) {
  key(k);
  body_ += number(value);
  return *this;
}
JsonLine& JsonLine::add(std::string_view k, std::int64_t value) {
  key(k);
  body_ += std::to_string(value);
  return *this;
}
JsonLine& JsonLine::add(std::string_view k, std::uint64_t value) {
  key(k);
  body_ += std::to_string(value);
  return *this;
}
JsonLine& JsonLine::add(std::string_view k, bool value) {
  key(k);
  body_ += value ? "true" : "false";
  return *this;
}
JsonLine& JsonLine::add(std::string_view k, std::string_view value) {
  key(k);
  body_ += quote(value);
  return *this;
}
JsonLine& JsonLine::add(std::string_view k, const std::vector<double>& values) {
  key(k);
  body_ += "[";
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i) body_ += ',';
    body_ += number(values[i]);
  }
  body_ += "]";
  return *this;
}
JsonLine& JsonLine::add(std::string_view k, const std::vector<std::uint32_t>& values) {
  key(k);
  body_ += "[";
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i) body_ += ',';
    body_ += std::to_string(values[i]);
  }
  body_ += "]";
  return *this;
}
JsonLine& JsonLine::add_raw(std::string_view k, std::string_view json) {
  key(k);
  body_ += json;
  return *this;
}

}  // namespace lander::learn
