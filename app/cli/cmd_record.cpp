#include "cli/commands.h"

#include <ostream>

namespace palpation::cli {

// Not built yet: says so instead of pretending to work.
int run_record(const CommandArgs&, std::ostream&, std::ostream& err) {
  err << "palpation record: not implemented yet\n";
  return 1;
}

}  // namespace palpation::cli
