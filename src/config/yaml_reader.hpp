// Strict reading of YAML configuration files (private to the config module): every map has a known
// set of keys, every scalar has the expected type, and every failure becomes a ConfigError naming
// the file, the line, the key path ("joints.LF_HFE.torque_limit_nm"), the value found and what is
// allowed. yaml-cpp stays out of the public headers.
#pragma once

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace stride::config::detail {

// "a.b" + "c" -> "a.b.c"; "" + "c" -> "c".
std::string join_key(const std::string& parent, std::string_view child);

// Number formatted for messages: shortest form that reads back the same ("0.5", "1e-05", "80").
std::string format_number(double v);

class YamlReader {
 public:
  // Parses the file; a missing file or a syntax error (with the parser's line and column) throws.
  explicit YamlReader(std::filesystem::path file);

  const std::filesystem::path& file() const { return file_; }
  const YAML::Node& root() const { return root_; }

  // 1-based line of a node, or 0 if yaml-cpp has none.
  static int line(const YAML::Node& node);
  // What a node holds, for "found ..." in messages: the scalar text, "a list", "a map", "nothing".
  static std::string describe(const YAML::Node& node);

  [[noreturn]] void fail(const YAML::Node& node, const std::string& key,
                         const std::string& message) const;
  [[noreturn]] void fail_line(int line, const std::string& key, const std::string& message) const;

  // Requires a map holding exactly `keys` (no unknown, none missing, no duplicates).
  void expect_map(const YAML::Node& node, const std::string& key,
                  const std::vector<std::string_view>& keys) const;
  // Requires a map; returns its keys in file order (the caller decides which are allowed).
  std::vector<std::string> map_keys(const YAML::Node& node, const std::string& key) const;
  // The key node (not the value) of `name` in a map, for errors about the key itself.
  YAML::Node key_node(const YAML::Node& map, std::string_view name) const;
  void expect_list(const YAML::Node& node, const std::string& key) const;

  double number(const YAML::Node& node, const std::string& key) const;
  // Number in [lo, hi] (each end open when the flag says so); `why` explains the bound if not
  // obvious, e.g. "drive_protocol.torque_nm max".
  double number_in(const YAML::Node& node, const std::string& key, double lo, double hi,
                   bool lo_open = false, bool hi_open = false, const std::string& why = "") const;
  std::int64_t integer(const YAML::Node& node, const std::string& key) const;
  std::int64_t integer_in(const YAML::Node& node, const std::string& key, std::int64_t lo,
                          std::int64_t hi) const;
  std::string string(const YAML::Node& node, const std::string& key) const;
  // List of numbers; size < 0 accepts any length.
  std::vector<double> numbers(const YAML::Node& node, const std::string& key, int size) const;

 private:
  std::filesystem::path file_;
  YAML::Node root_;
};

}  // namespace stride::config::detail
