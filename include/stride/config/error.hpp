// The one error type of start-up loading: it carries a message that names the file, the key (and
// line where known), the offending value and what is allowed, so that a user can fix the input
// without reading the code.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

namespace stride::config {

class ConfigError : public std::runtime_error {
 public:
  // file:line: key: message. line <= 0 leaves it out.
  ConfigError(const std::filesystem::path& file, int line, const std::string& key,
              const std::string& message);
  explicit ConfigError(const std::string& message) : std::runtime_error(message) {}
};

}  // namespace stride::config
