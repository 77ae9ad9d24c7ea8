// libFuzzer target for URDF -> GripperModel (sim/gripper.h FromUrdfString, urdfdom inside).
// Built by scripts/fuzz.sh only. Every input must parse or throw InputError; anything else
// is a finding. An accepted model is exercised across its angle range.
#include <console_bridge/console.h>

#include <cstdint>
#include <cstdlib>
#include <string>

#include "affordbench/core/error.h"
#include "affordbench/sim/gripper.h"

// urdfdom reports every parse error on stderr through console_bridge: millions of lines.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  console_bridge::setLogLevel(console_bridge::CONSOLE_BRIDGE_LOG_NONE);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string xml(reinterpret_cast<const char*>(data), size);
  try {
    const auto model = affordbench::GripperModel::FromUrdfString(xml, "fuzz.urdf");
    for (double t : {model->min_angle(), 0.5 * (model->min_angle() + model->max_angle()),
                     model->max_angle()}) {
      (void)model->LinkPoses(t);
      (void)model->CollisionBoxesInG(t);
      (void)model->X_GP(affordbench::GripperModel::kLeft, t);
      const double half_span = model->PadCentreHalfSpan(t);
      volatile double sink = model->Opening(t) + model->PadCentreDepth(t) +
                             model->AngleForHalfSpan(half_span) +
                             model->DepthForHalfSpan(half_span);
      (void)sink;
    }
  } catch (const affordbench::InputError&) {
    // the expected way to refuse input
  }
  return 0;
}
