// A candidate sweep: the dataset sampler's antipodal candidates on meshes, procedural objects
// and boxes, each run through the trial protocol. Prints per-object outcome counts, the
// unstable share and throughput, so physics changes can be measured on real scans.
//
//   sweep_bench [--candidates N] [--threads T] [--protocol FILE] [--density D] [--mass KG]
//               [--max-hulls H] [--poses-out DIR] [--seed S]  ITEM...
//   ITEM: a mesh file, a folder of meshes (*.obj *.stl *.ply *.glb), `procedural:CATEGORY:K`
//         (seeds 1..K), or `box:SX,SY,SZ` (metres).
#include <dirent.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/core/random.h"
#include "affordbench/sim/grasp_sampler.h"
#include "affordbench/sim/gripper.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/procedural.h"
#include "affordbench/sim/trial.h"

namespace ab = affordbench;

namespace {

struct Item {
  std::string name;
  ab::ObjectAsset asset;
  std::vector<Eigen::Isometry3d> poses;
};

std::vector<std::string> ListMeshes(const std::string& path) {
  std::vector<std::string> out;
  DIR* dir = opendir(path.c_str());
  if (!dir) return {path};
  while (dirent* e = readdir(dir)) {
    const std::string f = e->d_name;
    for (const char* ext : {".obj", ".stl", ".ply", ".glb", ".off"}) {
      if (f.size() > 4 && f.compare(f.size() - 4, 4, ext) == 0) out.push_back(path + "/" + f);
    }
  }
  closedir(dir);
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<Eigen::Isometry3d> Candidates(const ab::ObjectSolid& solid,
                                          const ab::GripperModel& gripper, int count,
                                          uint64_t seed) {
  const ab::SurfaceSamples surface = ab::SampleSurface(solid, 8192, seed);
  std::vector<Eigen::Isometry3d> poses;
  for (const auto& c : ab::SampleAntipodalCandidates(solid, surface, gripper, count, seed + 1)) {
    poses.push_back(c.X_OG);
  }
  return poses;
}

}  // namespace

int main(int argc, char** argv) {
  int candidates = 60, threads = 2, max_hulls = 0;
  bool verbose = false;
  uint64_t seed = 1;
  double density = -1.0, mass = -1.0;
  std::string protocol_file, poses_out;
  std::vector<std::string> specs;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "sweep_bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--candidates")
      candidates = std::stoi(next());
    else if (a == "--threads")
      threads = std::stoi(next());
    else if (a == "--seed")
      seed = std::stoull(next());
    else if (a == "--density")
      density = std::stod(next());
    else if (a == "--mass")
      mass = std::stod(next());
    else if (a == "--max-hulls")
      max_hulls = std::stoi(next());
    else if (a == "--protocol")
      protocol_file = next();
    else if (a == "--poses-out")
      poses_out = next();
    else if (a == "--verbose")
      verbose = true;
    else if (a == "--help" || a == "-h") {
      std::printf(
          "usage: sweep_bench [--candidates N] [--threads T] [--protocol FILE] "
          "[--density D] [--mass KG] [--max-hulls H] [--poses-out DIR] [--seed S] ITEM...\n"
          "--max-hulls: cap on a mesh's collision hulls (default: the loader's), to measure\n"
          "  trial cost against hull count\n"
          "ITEM: mesh file | folder | procedural:CATEGORY:K | box:SX,SY,SZ\n");
      return 0;
    } else
      specs.push_back(a);
  }
  try {
    const auto gripper = ab::GripperModel::Load(ab::GripperModel::DefaultUrdfPath());
    ab::ProtocolParams protocol;
    if (!protocol_file.empty()) protocol = ab::LoadProtocolFile(protocol_file);
    std::vector<Item> items;
    for (const std::string& spec : specs) {
      if (spec.rfind("procedural:", 0) == 0) {
        const std::string rest = spec.substr(11);
        const size_t colon = rest.find(':');
        const std::string category = rest.substr(0, colon);
        const int k = colon == std::string::npos ? 1 : std::stoi(rest.substr(colon + 1));
        for (int s = 1; s <= k; ++s) {
          const std::string id = category + "_" + std::to_string(s);
          const ab::ProceduralObject object = ab::GenerateProceduralObject(category, s, id);
          Item item{
              id,
              ab::ObjectFromParts(id, object.AllPieces(), density > 0 ? density : 150.0, false),
              {}};
          const ab::ObjectSolid solid(object);
          item.poses = Candidates(solid, *gripper, candidates, seed + s);
          items.push_back(std::move(item));
        }
      } else if (spec.rfind("box:", 0) == 0) {
        std::stringstream ss(spec.substr(4));
        Eigen::Vector3d size;
        char comma;
        ss >> size.x() >> comma >> size.y() >> comma >> size.z();
        Item item{spec, ab::BoxObject(size, density > 0 ? density : 150.0), {}};
        ab::TriangleMesh box_mesh;
        for (const auto& v : item.asset.parts[0].hull_vertices) box_mesh.vertices.push_back(v);
        // The 8 corners (bit 0 = +x, bit 1 = +y, bit 2 = +z), 12 outward triangles.
        const int faces[12][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6}, {0, 1, 5}, {0, 5, 4},
                                  {2, 6, 7}, {2, 7, 3}, {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
        for (const auto& f : faces) box_mesh.triangles.emplace_back(f[0], f[1], f[2]);
        const ab::ObjectSolid solid(spec, "box", box_mesh);
        item.poses = Candidates(solid, *gripper, candidates, seed);
        items.push_back(std::move(item));
      } else {
        for (const std::string& file : ListMeshes(spec)) {
          ab::ObjectLoadOptions load;
          if (density > 0) load.density_kg_m3 = density;
          if (max_hulls > 0) load.max_hulls = max_hulls;
          Item item{file.substr(file.find_last_of('/') + 1), ab::LoadObjectMesh(file, load), {}};
          const ab::ObjectSolid solid(item.name, "mesh", item.asset.mesh);
          item.poses = Candidates(solid, *gripper, candidates, seed);
          items.push_back(std::move(item));
        }
      }
    }
    for (Item& item : items) {
      if (mass > 0) {
        const double k = mass / item.asset.mass_kg;
        item.asset.mass_kg = mass;
        item.asset.I_Cm_O *= k;
      }
    }
    struct Job {
      size_t item, pose;
    };
    std::vector<Job> jobs;
    for (size_t i = 0; i < items.size(); ++i) {
      for (size_t k = 0; k < items[i].poses.size(); ++k) jobs.push_back({i, k});
    }
    std::vector<ab::TrialResult> results(jobs.size());
    std::atomic<size_t> next{0};
    std::atomic<double> cpu_total{0.0};
    const auto start = std::chrono::steady_clock::now();
    auto worker = [&]() {
      const double cpu0 = ab::ThreadCpuSeconds();
      for (size_t j; (j = next++) < jobs.size();) {
        const Item& item = items[jobs[j].item];
        results[j] = ab::RunTrial(*gripper, item.asset, item.poses[jobs[j].pose], protocol);
      }
      double expected = cpu_total.load();
      const double mine = ab::ThreadCpuSeconds() - cpu0;
      while (!cpu_total.compare_exchange_weak(expected, expected + mine)) {
      }
    };
    std::vector<std::thread> pool;
    for (int t = 0; t < std::max(1, threads); ++t) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    const char* names[] = {"success", "slipped", "empty", "collision_at_spawn", "unstable"};
    std::printf("%-28s %6s %8s %7s %7s %7s %7s %7s %7s %9s\n", "object", "hulls", "mass_g",
                "trials", "success", "slipped", "empty", "spawn", "unstab", "cpu_ms");
    std::map<int, long> total;
    size_t j = 0;
    for (size_t i = 0; i < items.size(); ++i) {
      std::map<int, long> counts;
      double cpu_ms = 0.0;
      std::ofstream poses;
      if (!poses_out.empty()) poses.open(poses_out + "/" + items[i].name + ".poses");
      for (size_t k = 0; k < items[i].poses.size(); ++k, ++j) {
        counts[static_cast<int>(results[j].outcome)]++;
        if (verbose) {
          const ab::TrialResult& r = results[j];
          std::printf(
              "  %s #%zu %s: moved %.1f mm %.3f rad, opening %.1f mm, contacts %zu/%zu, "
              "%.0f ms\n",
              items[i].name.c_str(), k, names[static_cast<int>(r.outcome)],
              1000 * r.object_translation_m, r.object_rotation_rad, 1000 * r.opening_after_close_m,
              r.contacts_after_close.size(), r.contacts_final.size(), 1000 * r.wall_time_s);
        }
        total[static_cast<int>(results[j].outcome)]++;
        cpu_ms += 1000.0 * results[j].wall_time_s;
        if (poses) {
          const Eigen::Quaterniond q(items[i].poses[k].linear());
          const Eigen::Vector3d t = items[i].poses[k].translation();
          poses.precision(17);
          poses << q.x() << ' ' << q.y() << ' ' << q.z() << ' ' << q.w() << ' ' << t.x() << ' '
                << t.y() << ' ' << t.z() << "  # " << names[static_cast<int>(results[j].outcome)]
                << '\n';
        }
      }
      const long n = static_cast<long>(items[i].poses.size());
      std::printf("%-28s %6zu %8.1f %7ld %7ld %7ld %7ld %7ld %7ld %9.1f\n", items[i].name.c_str(),
                  items[i].asset.parts.size(), 1000.0 * items[i].asset.mass_kg, n, counts[0],
                  counts[1], counts[2], counts[3], counts[4], n ? cpu_ms / n : 0.0);
    }
    const long n = static_cast<long>(jobs.size());
    std::printf("%-28s %6s %8s %7ld %7ld %7ld %7ld %7ld %7ld\n", "TOTAL", "", "", n, total[0],
                total[1], total[2], total[3], total[4]);
    std::printf(
        "unstable %.2f %%, success %.1f %%; %.1f trials/s wall on %d threads (%.1f s), "
        "%.2f ms CPU per trial\n",
        n ? 100.0 * total[4] / n : 0.0, n ? 100.0 * total[0] / n : 0.0, n / wall, threads, wall,
        n ? 1000.0 * cpu_total.load() / n : 0.0);
    (void)names;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sweep_bench: %s\n", e.what());
    return 2;
  }
  return 0;
}
