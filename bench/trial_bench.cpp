// The 40 mm box trial (shake-v2 defaults) against the bare Bullet stepping of the same scene:
// same world, bodies and number of steps, no protocol logic. Both are timed with the calling
// thread's CPU clock (the reported "Time"; wall time on a shared machine mostly measures the
// other processes). Run:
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

// The whole trial: world construction, spawn check, protocol, contact read-out.
void BM_BoxTrial(benchmark::State& state) {
  const BoxScene& s = Scene();
  long steps = 0;
  for (auto _ : state) {
    const double start = ThreadCpuSeconds();
    const TrialResult r = RunTrial(*s.gripper, s.box, s.X_OG, s.protocol);
    state.SetIterationTime(ThreadCpuSeconds() - start);
    steps = r.steps;
    benchmark::DoNotOptimize(r.outcome);
  }
  state.counters["steps"] = static_cast<double>(steps);
}
BENCHMARK(BM_BoxTrial)->UseManualTime()->Unit(benchmark::kMillisecond);

// The stepping loop only (world construction excluded, favouring "bare").
void BM_BareSteppingSameScene(benchmark::State& state) {
  const BoxScene& s = Scene();
  const long steps = RunTrial(*s.gripper, s.box, s.X_OG, s.protocol).steps;
  for (auto _ : state) {
    state.SetIterationTime(RunBareStepping(*s.gripper, s.box, s.X_OG, s.protocol, steps));
  }
  state.counters["steps"] = static_cast<double>(steps);
}
BENCHMARK(BM_BareSteppingSameScene)->UseManualTime()->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace affordbench

BENCHMARK_MAIN();
