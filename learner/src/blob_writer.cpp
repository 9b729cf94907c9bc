#include "lander/learn/blob_writer.hpp"

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string_view>

#include "lander/fw/crc32.hpp"
#include "lander/learn/experiment.hpp"
#include "lander/learn/golden.hpp"

namespace lander::learn {

namespace {

using namespace fw::blob_layout;

template <class T>
void put(std::vector<std::uint8_t>& b, std::size_t at, T v) {
  std::memcpy(b.data() + at, &v, sizeof v);
}

void put_bounds(std::vector<std::uint8_t>& b, std::size_t at, const ActorBounds& a) {
  put(b, at, a.a_min);
  put(b, at + 8, a.a_max);
  put(b, at + 16, a.sigma_min);
  put(b, at + 24, a.sigma_max);
}

std::size_t align_up(std::size_t v, std::size_t a) { return (v + a - 1) / a * a; }

// identifier(::identifier)*, no identifier a keyword: the name is pasted into `namespace NS {`.
bool is_namespace_name(std::string_view ns) {
  static constexpr std::string_view kKeywords[] = {
      "alignas", "alignof", "and", "and_eq", "asm", "auto", "bitand", "bitor", "bool", "break", "case", "catch",
      "char", "char8_t", "char16_t", "char32_t", "class", "compl", "concept", "const", "consteval", "constexpr",
      "constinit", "const_cast", "continue", "co_await", "co_return", "co_yield", "decltype", "default", "delete",
      "do", "double", "dynamic_cast", "else", "enum", "explicit", "export", "extern", "false", "float", "for",
      "friend", "goto", "if", "inline", "int", "long", "mutable", "namespace", "new", "noexcept", "not", "not_eq",
      "nullptr", "operator", "or", "or_eq", "private", "protected", "public", "register", "reinterpret_cast",
      "requires", "return", "short", "signed", "sizeof", "static", "static_assert", "static_cast", "struct",
      "switch", "template", "this", "thread_local", "throw", "true", "try", "typedef", "typeid", "typename",
      "union", "unsigned", "using", "virtual", "void", "volatile", "wchar_t", "while", "xor", "xor_eq"};
  auto ident_char = [](char c, bool first) {
    return c == '_' || (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (!first && c >= '0' && c <= '9');
  };
  std::size_t start = 0;
  while (true) {
    const std::size_t sep = ns.find("::", start);
    const std::string_view id = ns.substr(start, sep == std::string_view::npos ? std::string_view::npos : sep - start);
    if (id.empty() || !ident_char(id[0], true)) return false;
    for (char c : id) {
      if (!ident_char(c, false)) return false;
    }
    for (std::string_view k : kKeywords) {
      if (id == k) return false;
    }
    // Reserved to the implementation ([lex.name]): a double underscore anywhere, or an underscore
    // and a capital at the start; and a top-level std is the standard library's. (The source
    // names ::std and ::lander absolutely, so a nested std or lander is harmless.)
    if (id.find("__") != std::string_view::npos || (id.size() > 1 && id[0] == '_' && id[1] >= 'A' && id[1] <= 'Z')) return false;
    if (start == 0 && (id == "std" || id == "main")) return false;  // main: the program's function
    // Macros of the C library headers that a firmware source commonly includes: they would expand.
    for (std::string_view m : {"NULL", "EOF", "errno", "stdin", "stdout", "stderr", "assert", "offsetof"}) {
      if (id == m) return false;
    }
    if (sep == std::string_view::npos) return true;
    start = sep + 2;
  }
}

}  // namespace

double i16_scale(const ParamRow* rows, std::uint32_t count, int param) {
  double m = 0.0;
  for (std::uint32_t i = 0; i < count; ++i) m = std::max(m, std::abs(static_cast<double>(rows[i].p[param])));
  return m > 0.0 ? m / 32767.0 : 1.0 / 32767.0;
}

std::vector<std::uint8_t> make_blob(const fw::TileCoderConfig& config, const ParameterTable& table, bool truncated,
                                    const ExportOptions& options) {
  const fw::Layout layout = fw::make_layout(config);
  if (!layout.ok() || layout.table_size != table.size()) throw std::invalid_argument("the table does not match the configuration");
  struct Out {
    fw::TableId id;
    int param;
  };
  std::vector<Out> tables = {{fw::kThrustMu, kThrustMu}, {fw::kRcsMu, kRcsMu}};
  if (options.with_sigma) tables.insert(tables.end(), {{fw::kThrustS, kThrustS}, {fw::kRcsS, kRcsS}});
  const std::size_t element = options.dtype == Dtype::f32 ? 4 : 2;
  const std::size_t table_bytes = element * table.size();
  const std::size_t payload = align_up(fw::kBlobHeaderBytes + tables.size() * fw::kBlobDirectoryEntryBytes, fw::kBlobPayloadAlign);
  std::size_t cursor = payload;
  std::vector<std::size_t> offsets;
  for (std::size_t i = 0; i < tables.size(); ++i) {
    offsets.push_back(cursor);
    cursor = align_up(cursor + table_bytes, fw::kBlobPayloadAlign);
  }
  const std::size_t payload_bytes = offsets.back() + table_bytes - payload;
  const std::size_t total = payload + payload_bytes + 4;
  if (total > 0xFFFFFFFFu) throw std::invalid_argument("the policy is too large for a blob (4 GiB)");
  std::vector<std::uint8_t> b(total, 0);

  std::memcpy(b.data() + kMagic, fw::kBlobMagic, sizeof fw::kBlobMagic);
  put<std::uint16_t>(b, kVersion, fw::kBlobVersion);
  put<std::uint16_t>(b, kHeaderBytes, static_cast<std::uint16_t>(fw::kBlobHeaderBytes));
  put<std::uint32_t>(b, kByteOrder, fw::kBlobByteOrder);
  put<std::uint32_t>(b, kTotalBytes, static_cast<std::uint32_t>(total));
  put<std::uint64_t>(b, kFingerprint, fw::config_fingerprint(config));
  put<std::uint32_t>(b, kPayloadOffset, static_cast<std::uint32_t>(payload));
  put<std::uint32_t>(b, kPayloadBytes, static_cast<std::uint32_t>(payload_bytes));
  for (int v = 0; v < fw::kVariables; ++v) {
    const fw::VariableSpec& s = config.variables[static_cast<std::size_t>(v)];
    const std::size_t at = kVariableSpecs + static_cast<std::size_t>(v) * kVariableBytes;
    put(b, at, s.width);
    put(b, at + 8, s.lo);
    put(b, at + 16, s.hi);
    put<std::int32_t>(b, at + 24, s.tiles);
    put<std::int32_t>(b, at + 28, s.offsets);
    b[at + 32] = s.wraps ? 1 : 0;
  }
  b[kSubsets] = config.subset_sizes;
  b[kFlags] = truncated ? static_cast<std::uint8_t>(fw::kBlobFlagTruncated) : 0;
  put<std::int32_t>(b, kHashBits, config.hash_bits);
  put(b, kExponent, config.exponent);
  put(b, kLambda, config.lambda);
  put(b, kGamma, config.gamma);
  put(b, kThreshold, config.threshold);
  put_bounds(b, kThrustBounds, thrust_bounds());
  put_bounds(b, kRcsBounds, rcs_bounds());
  put<std::uint32_t>(b, kTableCount, static_cast<std::uint32_t>(tables.size()));
  put<std::uint32_t>(b, kTableEntries, table.size());

  for (std::size_t i = 0; i < tables.size(); ++i) {
    const std::size_t e = fw::kBlobHeaderBytes + i * fw::kBlobDirectoryEntryBytes;
    const char* name = fw::kTableNames[tables[i].id];
    std::memcpy(b.data() + e + kEntryName, name, std::strlen(name));
    const double scale = options.dtype == Dtype::f32 ? 1.0 : i16_scale(table.data(), table.size(), tables[i].param);
    put<std::uint32_t>(b, e + kEntryType, static_cast<std::uint32_t>(options.dtype == Dtype::f32 ? fw::TableType::f32 : fw::TableType::i16));
    put(b, e + kEntryScale, scale);
    put<std::uint32_t>(b, e + kEntryOffset, static_cast<std::uint32_t>(offsets[i]));
    put<std::uint32_t>(b, e + kEntryBytes, static_cast<std::uint32_t>(table_bytes));
    const ParamRow* rows = table.data();
    for (std::uint32_t r = 0; r < table.size(); ++r) {
      const double w = rows[r].p[tables[i].param];
      if (!std::isfinite(w)) throw std::runtime_error("the table holds a non-finite weight: the run diverged");
      if (options.dtype == Dtype::f32) {
        const float f = static_cast<float>(w);
        if (!std::isfinite(f)) throw std::runtime_error("a weight does not fit in f32");
        put(b, offsets[i] + 4u * r, f);
      } else {
        const double q = std::round(w / scale);
        put(b, offsets[i] + 2u * r, static_cast<std::int16_t>(std::clamp(q, -32767.0, 32767.0)));
      }
    }
  }
  put<std::uint32_t>(b, total - 4, fw::crc32_update(0, b.data(), total - 4));
  return b;
}

std::string make_cpp_source(const std::vector<std::uint8_t>& blob, const fw::TileCoderConfig& c, const std::string& ns) {
  if (!is_namespace_name(ns)) {
    throw std::invalid_argument("'" + printable(ns) + "' is not a C++ namespace name (identifiers joined by ::, no keywords or reserved names)");
  }
  auto d = [](double v) { return hex_double(v); };
  std::string s;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%016" PRIx64, fw::config_fingerprint(c));
  const std::string fp = buf;
  s += "// Generated by `lander export --cpp`: a policy blob and the tile-coder configuration it was\n";
  s += "// exported for. Do not edit. Fingerprint " + fp + ".\n";
  s += "#include <cstddef>\n#include <cstdint>\n\n#include \"lander/fw/blob.hpp\"\n\n";
  s += "namespace " + ns + " {\n\n";
  s += "struct Config {\n  static constexpr ::lander::fw::TileCoderConfig value{\n      {{\n";
  for (const fw::VariableSpec& v : c.variables) {
    std::snprintf(buf, sizeof buf, "          {%s, %d, %d, %s, %s, %s},\n", d(v.width).c_str(), v.tiles, v.offsets,
                  d(v.lo).c_str(), d(v.hi).c_str(), v.wraps ? "true" : "false");
    s += buf;
  }
  std::snprintf(buf, sizeof buf, "      }},\n      %u,\n      %s,\n      %d,\n      %s,\n      %s,\n      %s,\n  };\n};\n",
                static_cast<unsigned>(c.subset_sizes), d(c.exponent).c_str(), c.hash_bits, d(c.lambda).c_str(),
                d(c.gamma).c_str(), d(c.threshold).c_str());
  s += buf;
  s += "static_assert(::lander::fw::config_fingerprint(Config::value) == 0x" + fp + "ULL);\n\n";
  s += "#ifdef LANDER_CONTROLLER_CONFIG\n";
  s += "static_assert(::lander::fw::same_config(Config::value, LANDER_CONTROLLER_CONFIG::value),\n";
  s += "              \"this policy was exported for another tile-coder configuration than the controller's\");\n";
  s += "#endif\n\n";
  // The bytes as little-endian 32-bit words: a quarter of the tokens of a byte list, so even an
  // 8 MiB table compiles in seconds. The blob reader requires a little-endian target anyway.
  s += "static_assert(::lander::fw::kBlobByteOrder == 0x01020304u);\n";
  s += "extern const unsigned char* const blob;\nextern const ::std::size_t blob_size;\n";
  std::snprintf(buf, sizeof buf, "const ::std::size_t blob_size = %zu;\n", blob.size());
  s += buf;
  // The .tables section: firmware/target/ld/sections.ld places it in the board's large memory.
  // alignas first: clang rejects it after a GNU attribute ("an attribute list cannot appear here").
  s += "namespace {\nalignas(64) __attribute__((section(\".tables\"), used)) const ::std::uint32_t words[] = {";
  for (std::size_t i = 0; i < blob.size(); i += 4) {
    std::uint32_t w = 0;
    for (std::size_t b = 0; b < 4 && i + b < blob.size(); ++b) w |= static_cast<std::uint32_t>(blob[i + b]) << (8 * b);
    if (i % 64 == 0) s += "\n   ";
    std::snprintf(buf, sizeof buf, " 0x%08x,", w);
    s += buf;
  }
  s += "\n};\n}  // namespace\n";
  s += "const unsigned char* const blob = reinterpret_cast<const unsigned char*>(words);\n";
  s += "\n}  // namespace " + ns + "\n";
  return s;
}

}  // namespace lander::learn
