// gnuplot runs for the verbs' plots.
#include "stride/app/plot.hpp"

#include <cstdlib>

namespace stride::app {

bool run_gnuplot(const std::string& dir, const std::function<void(std::FILE*)>& write_script) {
  const std::string script = dir + "/plot.gp";
  std::FILE* f = std::fopen(script.c_str(), "w");
  if (!f) return false;
  write_script(f);
  if (std::fclose(f) != 0) return false;
  const std::string cmd = "gnuplot '" + script + "' 2>'" + dir + "/plot.err'";
  return std::system(cmd.c_str()) == 0;
}

}  // namespace stride::app
