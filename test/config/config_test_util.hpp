// Helpers for the config tests: copy shipped data files into a scratch directory, edit them by
// exact string replacement, and check that the resulting ConfigError says where and what.
#pragma once

#include <gtest/gtest.h>

#include <unistd.h>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <sstream>
#include <stdexcept>
#include <string>

#include "stride/config/error.hpp"

namespace stride::config::test {

inline std::filesystem::path source_dir() { return STRIDE_SOURCE_DIR; }
inline std::filesystem::path board_dir() { return source_dir() / "boards" / "anymal_c"; }
inline std::filesystem::path calib_dir() { return source_dir() / "calib" / "anymal_c_sim"; }

inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error("cannot read " + p.string());
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void write_text(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p);
  out << text;
  if (!out) throw std::runtime_error("cannot write " + p.string());
}

// `from` must occur exactly once, so that an edit can never silently miss its target.
inline std::string replace_once(const std::string& text, const std::string& from,
                                const std::string& to) {
  const auto at = text.find(from);
  if (at == std::string::npos || text.find(from, at + 1) != std::string::npos) {
    throw std::logic_error("test edit: \"" + from + "\" does not occur exactly once");
  }
  return text.substr(0, at) + to + text.substr(at + from.size());
}

// 1-based line of the first `needle` at or after the first `after` (if given).
inline int line_of(const std::string& text, const std::string& needle,
                   const std::string& after = "") {
  const auto start = after.empty() ? 0 : text.find(after);
  const auto at = text.find(needle, start == std::string::npos ? 0 : start);
  if (start == std::string::npos || at == std::string::npos) {
    throw std::logic_error("test: \"" + needle + "\" not found");
  }
  int line = 1;
  for (std::size_t i = 0; i < at; ++i) line += text[i] == '\n';
  return line;
}

// A fresh directory, removed again when the test ends.
class ScratchDir {
 public:
  ScratchDir() {
    static std::atomic<int> counter{0};
    path_ = std::filesystem::temp_directory_path() /
            ("stride_config_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;

  const std::filesystem::path& path() const { return path_; }

  // Copies every file of `from` here.
  void copy_from(const std::filesystem::path& from) const {
    for (const auto& e : std::filesystem::directory_iterator(from)) {
      if (e.is_regular_file()) std::filesystem::copy_file(e.path(), path_ / e.path().filename());
    }
  }

 private:
  std::filesystem::path path_;
};

// Runs `load`, which must throw ConfigError; returns its message ("" after a test failure).
inline std::string config_error(const std::function<void()>& load) {
  try {
    load();
  } catch (const ConfigError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected ConfigError, got another exception: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected ConfigError, nothing was thrown";
  return "";
}

inline void expect_contains(const std::string& message, std::initializer_list<std::string> parts) {
  for (const auto& p : parts) {
    EXPECT_NE(message.find(p), std::string::npos) << "missing \"" << p << "\" in: " << message;
  }
}

}  // namespace stride::config::test
