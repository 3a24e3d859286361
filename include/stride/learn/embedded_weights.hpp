// The trained initializers built into the executable: every weights/<name>.bin of the source
// tree at build time (cmake/embed_weights.cmake), looked up by name ("trot_flat", ...).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

namespace stride::learn {

struct EmbeddedWeights {
  const char* name;  // the file name without .bin
  const std::uint8_t* data;
  std::size_t size;
  double cost_threshold;  // the fit report's (weights/<name>.bin.txt); 0: none
};

std::span<const EmbeddedWeights> embedded_weights();

}  // namespace stride::learn
