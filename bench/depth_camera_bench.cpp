// Render time per partial view (the virtual D435, sim/depth_camera.h): depth render, noise,
// back-projection, voxel grid + farthest-point thinning to 2048 points. Medians of 5
// repetitions. A mesh of one's own: AFFORDBENCH_VIEW_MESH=/path/to/mesh.obj (metres, z up).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdlib>

#include "affordbench/sim/depth_camera.h"
#include "affordbench/sim/object.h"

namespace {

using affordbench::TriangleMesh;

// A 10 cm UV sphere with 2 * rings * segments triangles (20,000 here: a scan's size).
TriangleMesh Sphere(int rings = 100, int segments = 100) {
  TriangleMesh m;
  const double r = 0.05, pi = 3.14159265358979323846;
  for (int i = 0; i <= rings; ++i) {
    const double theta = pi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * pi * j / segments;
      m.vertices.emplace_back(r * std::sin(theta) * std::cos(phi),
                              r * std::sin(theta) * std::sin(phi), r * std::cos(theta));
    }
  }
  for (int i = 0; i < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      const int a = i * segments + j, b = i * segments + (j + 1) % segments;
      const int c = a + segments, d = b + segments;
      m.triangles.emplace_back(a, c, b);
      m.triangles.emplace_back(b, c, d);
    }
  }
  return m;
}

void RunView(benchmark::State& state, const TriangleMesh& mesh, bool noise, double distance_m) {
  affordbench::render::PartialViewOptions options;
  options.pose.azimuth_deg = 30;
  options.pose.elevation_deg = 30;
  options.pose.distance_m = distance_m;
  options.noise.enabled = noise;
  int64_t seen = 0;
  for (auto _ : state) {
    const affordbench::render::PartialView view =
        affordbench::render::RenderPartialView(mesh, options);
    seen = view.seen_points;
    benchmark::DoNotOptimize(view.points.data());
  }
  state.counters["seen_points"] = static_cast<double>(seen);
  state.counters["triangles"] = static_cast<double>(mesh.triangles.size());
}

void BM_PartialViewSphere(benchmark::State& state) {
  static const TriangleMesh mesh = Sphere();
  RunView(state, mesh, state.range(0) != 0, 0.5);
}
BENCHMARK(BM_PartialViewSphere)
    ->Arg(0)
    ->Arg(1)
    ->ArgName("noise")
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(5)
    ->ReportAggregatesOnly(true);

void BM_PartialViewSphereClose(benchmark::State& state) {
  static const TriangleMesh mesh = Sphere();
  RunView(state, mesh, true, 0.25);  // ~4x the pixels on the object
}
BENCHMARK(BM_PartialViewSphereClose)
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(5)
    ->ReportAggregatesOnly(true);

void BM_PartialViewMeshFile(benchmark::State& state) {
  const char* path = std::getenv("AFFORDBENCH_VIEW_MESH");
  if (!path) {
    state.SkipWithError("set AFFORDBENCH_VIEW_MESH to a mesh file to time it");
    return;
  }
  affordbench::ObjectLoadOptions load;
  load.decomposition = "hull";
  static const TriangleMesh mesh = affordbench::LoadObjectMesh(path, load).mesh;
  RunView(state, mesh, true, 0.5);
}
BENCHMARK(BM_PartialViewMeshFile)
    ->Unit(benchmark::kMillisecond)
    ->Repetitions(5)
    ->ReportAggregatesOnly(true);

}  // namespace

BENCHMARK_MAIN();
