#include <hal/types.h>

namespace palpation::hal {

const char* to_string(SourceId id) {
  switch (id) {
    case SourceId::Left: return "left";
    case SourceId::Right: return "right";
    case SourceId::Mono: return "mono";
  }
  return "unknown";
}

}  // namespace palpation::hal
