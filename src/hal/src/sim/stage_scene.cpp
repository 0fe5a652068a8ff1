// Stage scenario (thesis fig. 2.16-2.18): placeholder until implemented.
#include "sim/scene.h"

#include <core/result.h>

#include <memory>

namespace palpation::hal::sim {

Result<std::unique_ptr<Scene>> make_stage_scene(const SimRigOptions&, const StereoModel&) {
  return Result<std::unique_ptr<Scene>>::failure("stage scenario not implemented yet");
}

}  // namespace palpation::hal::sim
