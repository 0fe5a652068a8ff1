#include "cli/commands.h"

#include <iostream>

int main(int argc, char** argv) {
  std::ios::sync_with_stdio(false);
  palpation::cli::CommandArgs args(argv + 1, argv + argc);
  return palpation::cli::run_main(args, std::cout, std::cerr);
}
