#include "cli/commands.h"

#include <ostream>

namespace palpation::cli {

// Not built yet: says so instead of pretending to work.
int run_replay(const CommandArgs&, std::ostream&, std::ostream& err) {
  err << "palpation replay: not implemented yet\n";
  return 1;
}

}  // namespace palpation::cli
