// The 40 mm box trial (shake-v1 defaults) against the bare Bullet stepping of the same scene:
// same world, bodies and number of steps, no protocol logic. Run:
//   build/bench/trial_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cmath>

#include "affordbench/sim/gripper.h"
#include "affordbench/sim/trial.h"

namespace affordbench {
namespace {

struct BoxScene {
  std::shared_ptr<const GripperModel> gripper = GripperModel::Load(GripperModel::DefaultUrdfPath());
  ObjectAsset box = BoxObject(Eigen::Vector3d(0.04, 0.04, 0.04));
  Eigen::Isometry3d X_OG = [] {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    X.translation() = Eigen::Vector3d(0, 0, 0.13);
    return X;
  }();
  ProtocolParams protocol;
};

const BoxScene& Scene() {
  static const BoxScene scene;
  return scene;
}

void BM_BoxTrial(benchmark::State& state) {
  const BoxScene& s = Scene();
  long steps = 0;
  for (auto _ : state) {
    const TrialResult r = RunTrial(*s.gripper, s.box, s.X_OG, s.protocol);
    steps = r.steps;
    benchmark::DoNotOptimize(r.outcome);
  }
  state.counters["steps"] = static_cast<double>(steps);
  state.counters["trials/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_BoxTrial)->Unit(benchmark::kMillisecond);

void BM_BareSteppingSameScene(benchmark::State& state) {
  const BoxScene& s = Scene();
  const long steps = RunTrial(*s.gripper, s.box, s.X_OG, s.protocol).steps;
  for (auto _ : state) {
    // Timed part: the stepping loop only (world construction excluded, favouring "bare").
    const double seconds = RunBareStepping(*s.gripper, s.box, s.X_OG, s.protocol, steps);
    state.SetIterationTime(seconds);
  }
  state.counters["steps"] = static_cast<double>(steps);
}
BENCHMARK(BM_BareSteppingSameScene)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace affordbench

BENCHMARK_MAIN();
