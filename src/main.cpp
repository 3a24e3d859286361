// build/stride: the one executable that is flashed and regression-tested. All logic is in the
// app library; this file only hands over the command line.
#include "stride/app/cli.hpp"

int main(int argc, char** argv) { return stride::app::main(argc, argv); }
