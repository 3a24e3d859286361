// ConfigError's message layout, "FILE:LINE: KEY: MESSAGE", the one editors and terminals turn into
// a link to the offending line.
#include "stride/config/error.hpp"

namespace stride::config {

namespace {

std::string format(const std::filesystem::path& file, int line, const std::string& key,
                   const std::string& message) {
  std::string out = file.string();
  // append() rather than ":" + to_string(): g++ 12 warns falsely (-Wrestrict) on the latter.
  if (line > 0) out.append(":").append(std::to_string(line));
  out += ": ";
  if (!key.empty()) out += key + ": ";
  out += message;
  return out;
}

}  // namespace

ConfigError::ConfigError(const std::filesystem::path& file, int line, const std::string& key,
                         const std::string& message)
    : std::runtime_error(format(file, line, key, message)) {}

}  // namespace stride::config
