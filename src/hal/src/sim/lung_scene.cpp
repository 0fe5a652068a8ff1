// Lung scenario (thesis ch. 3): placeholder until implemented.
#include "sim/scene.h"

#include <core/result.h>

#include <memory>

namespace palpation::hal::sim {

Result<std::unique_ptr<Scene>> make_lung_scene(const SimRigOptions&, const StereoModel&) {
  return Result<std::unique_ptr<Scene>>::failure("lung scenario not implemented yet");
}

}  // namespace palpation::hal::sim
