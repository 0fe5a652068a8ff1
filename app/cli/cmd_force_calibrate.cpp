#include "cli/commands.h"

#include <ostream>

namespace palpation::cli {

// Not built yet: says so instead of pretending to work.
int run_force_calibrate(const CommandArgs&, std::ostream&, std::ostream& err) {
  err << "palpation force-calibrate: not implemented yet\n";
  return 1;
}

}  // namespace palpation::cli
