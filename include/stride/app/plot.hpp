// The plots of the verbs (run, plan, train eval): a gnuplot script written next to the data and
// run there, so a user can edit and rerun it; gnuplot's complaints go to plot.err beside it.
#pragma once

#include <cstdio>
#include <functional>
#include <string>

namespace stride::app {

// Writes dir/plot.gp with `write_script` and runs gnuplot on it. False when the script cannot be
// written or gnuplot fails (missing, or an error in dir/plot.err).
bool run_gnuplot(const std::string& dir, const std::function<void(std::FILE*)>& write_script);

}  // namespace stride::app
