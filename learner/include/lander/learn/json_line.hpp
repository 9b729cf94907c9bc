// One JSON object on one line, written in insertion order: the output format of every `lander`
// subcommand. Doubles are written with 17 significant digits (round-trip exact).
#pragma once
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace lander::learn {

class JsonLine {
 public:
  JsonLine& add(std::string_view key, double value);
  JsonLine& add(std::string_view key, std::int64_t value);
  JsonLine& add(std::string_view key, std::uint64_t value);
  JsonLine& add(std::string_view key, int value) { return add(key, static_cast<std::int64_t>(value)); }
  JsonLine& add(std::string_view key, unsigned value) { return add(key, static_cast<std::uint64_t>(value)); }
  JsonLine& add(std::string_view key, bool value);
  JsonLine& add(std::string_view key, std::string_view value);
  JsonLine& add(std::string_view key, const char* value) { return add(key, std::string_view(value)); }
  JsonLine& add(std::string_view key, const std::vector<double>& values);
  JsonLine& add(std::string_view key, const std::vector<std::uint32_t>& values);
  // A value that is already JSON (an object or array).
  JsonLine& add_raw(std::string_view key, std::string_view json);
  std::string str() const { return body_ + "}"; }

  static std::string number(double value);  // 17 significant digits; non-finite -> null
  static std::string quote(std::string_view text);

 private:
  void key(std::string_view k);
  std::string body_ = "{";
};

}  // namespace lander::learn
