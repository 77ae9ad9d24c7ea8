// Object loading cost: a scan-like 16k-face mesh in three formats, a concave 16k-face mesh
// that gets decomposed, CAD-like concave shapes, and a procedural object from parts.
// Counters: hulls (collision parts), tris (surface triangles after clean-up), coll_over_V
// (sum of hull volumes / enclosed volume; 1.0 is a perfect decomposition).
#include <benchmark/benchmark.h>

#include <string>

#include "../tests/objects/mesh_fixtures.h"
#include "affordbench/sim/object.h"

namespace affordbench {
namespace {

struct FixtureFiles {
  std::string dir;
  ~FixtureFiles() { fixtures::RemoveTree(dir); }
};

const std::string& FixtureDir() {
  static const FixtureFiles files{[] {
    const std::string d = fixtures::MakeTempDir();
    const TriangleMesh scan = fixtures::ScannedBlob({0.21, -0.13, 0.07}, true);
    fixtures::WriteObj(d + "/scan.obj", scan);
    fixtures::WritePly(d + "/scan.ply", scan, true);
    fixtures::WriteBinaryStl(d + "/scan.stl", scan);
    fixtures::WritePly(d + "/banana.ply", fixtures::Banana(), true);
    fixtures::WriteObj(d + "/l.obj", fixtures::LShape(0.04));
    fixtures::WriteObj(d + "/u.obj", fixtures::UShape(0.02, 0.03));
    fixtures::WriteObj(d + "/box.obj", fixtures::Box({0.04, 0.04, 0.04}, {0, 0, 0}));
    return d;
  }()};
  return files.dir;
}

void Load(benchmark::State& state, const std::string& file, const std::string& mode) {
  const std::string path = FixtureDir() + "/" + file;
  ObjectLoadOptions options;
  options.decomposition = mode;
  ObjectAsset asset;
  for (auto _ : state) {
    asset = LoadObjectMesh(path, options);
    benchmark::DoNotOptimize(asset.mass_kg);
  }
  state.counters["hulls"] = static_cast<double>(asset.parts.size());
  state.counters["tris"] = static_cast<double>(asset.mesh.triangles.size());
  state.counters["coll_over_V"] = asset.collision_volume_m3 / asset.volume_m3;
  state.counters["hull_over_V"] = asset.hull_volume_m3 / asset.volume_m3;
}

BENCHMARK_CAPTURE(Load, ScanObj16k, std::string("scan.obj"), std::string("auto"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Load, ScanPly16k, std::string("scan.ply"), std::string("auto"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Load, ScanStl16k, std::string("scan.stl"), std::string("auto"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Load, ScanPly16kForcedDecomposition, std::string("scan.ply"),
                  std::string("decompose"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Load, BananaPly16kDecomposed, std::string("banana.ply"), std::string("auto"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Load, LShapeDecomposed, std::string("l.obj"), std::string("auto"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Load, UShapeDecomposed, std::string("u.obj"), std::string("auto"))
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(Load, Box40mm, std::string("box.obj"), std::string("auto"))
    ->Unit(benchmark::kMillisecond);

void FromParts(benchmark::State& state) {
  const std::vector<TriangleMesh> parts = {
      fixtures::Box({0.06, 0.06, 0.10}, {0, 0, 0.05}),
      fixtures::Box({0.02, 0.01, 0.06}, {0.045, 0, 0.05}),
      fixtures::Sphere(
          24, 24, [](double, double) { return 0.01; }, Eigen::Vector3d(0, 0, 0.11))};
  for (auto _ : state) {
    const ObjectAsset asset = ObjectFromParts("mug-like", parts, 150.0, false);
    benchmark::DoNotOptimize(asset.mass_kg);
  }
}
BENCHMARK(FromParts)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace affordbench

BENCHMARK_MAIN();
