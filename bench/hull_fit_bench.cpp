// Hull-fit table: for every mesh in the given folders (and the procedural categories), the
// collision hull count, the hull-fit shares (surface samples > 1 mm outside every hull / > 1 mm
// inside some hull), the load time and the mass. A measuring command, not a test:
//   build/bench/hull_fit_bench [--procedural N] [--max-hulls N] [--csv] DIR_OR_MESH...
// Prints one row per object, then per folder the worst case and how many miss the goal.
#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/core/random.h"
#include "affordbench/sim/object.h"
#include "affordbench/sim/object_check.h"
#include "affordbench/sim/procedural.h"

namespace {

using namespace affordbench;

struct Row {
  std::string group, name;
  int hulls = 0, max_vertices = 0;
  double outside = 0, buried = 0, overhang = 0, max_outside_mm = 0, max_buried_mm = 0, load_ms = 0;
  double mass_g = 0, volume_cm3 = 0, union_cm3 = 0, hull_cm3 = 0;
  std::string method;
  bool ok = false;
};

bool IsDir(const std::string& path) {
  struct stat st {};
  return stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::vector<std::string> MeshesIn(const std::string& dir) {
  std::vector<std::string> files;
  if (DIR* d = opendir(dir.c_str())) {
    while (const dirent* e = readdir(d)) {
      const std::string name = e->d_name;
      for (const char* ext : {".obj", ".ply", ".stl", ".glb", ".off"}) {
        if (name.size() > 4 && name.compare(name.size() - 4, 4, ext) == 0) {
          files.push_back(dir + "/" + name);
        }
      }
    }
    closedir(d);
  }
  std::sort(files.begin(), files.end());
  return files;
}

Row Measure(const std::string& group, const std::string& name, const ObjectAsset& asset,
            double load_ms) {
  const ObjectCheck check = CheckObject(asset);
  Row r;
  r.group = group;
  r.name = name;
  r.hulls = static_cast<int>(asset.parts.size());
  for (const ConvexPart& p : asset.parts) {
    r.max_vertices = std::max(r.max_vertices, static_cast<int>(p.hull_vertices.size()));
  }
  r.outside = check.fit.outside_share;
  r.buried = check.fit.buried_share;
  r.overhang = check.fit.overhang_share;
  r.max_outside_mm = check.fit.max_outside_m * 1e3;
  r.max_buried_mm = check.fit.max_buried_m * 1e3;
  r.load_ms = load_ms;
  r.mass_g = asset.mass_kg * 1e3;
  r.volume_cm3 = asset.volume_m3 * 1e6;
  r.union_cm3 = check.fit.union_volume_m3 * 1e6;
  r.hull_cm3 = asset.hull_volume_m3 * 1e6;
  r.method = asset.volume_method;
  r.ok = check.fit.MeetsGoal();
  return r;
}

void Print(const Row& r, bool csv) {
  if (csv) {
    std::printf("%s,%s,%d,%d,%.4f,%.4f,%.4f,%.2f,%.2f,%.1f,%.2f,%.3f,%.3f,%.3f,%s\n",
                r.group.c_str(), r.name.c_str(), r.hulls, r.max_vertices, 100 * r.outside,
                100 * r.buried, 100 * r.overhang, r.max_outside_mm, r.max_buried_mm, r.load_ms,
                r.mass_g, r.volume_cm3, r.union_cm3, r.hull_cm3, r.method.c_str());
  } else {
    std::printf(
        "%-28s %5d %4d  %6.2f%% %6.2f%% %6.2f%%  %5.2f %5.2f  %7.0f  %8.2f  %7.2f %7.2f %7.2f "
        "%s%s\n",
        r.name.c_str(), r.hulls, r.max_vertices, 100 * r.outside, 100 * r.buried, 100 * r.overhang,
        r.max_outside_mm, r.max_buried_mm, r.load_ms, r.mass_g, r.volume_cm3, r.union_cm3,
        r.hull_cm3, r.method.c_str(), r.ok ? "" : "  MISS");
  }
  std::fflush(stdout);
}

void Summary(const std::string& group, const std::vector<Row>& rows) {
  if (rows.empty()) return;
  double worst_out = 0, worst_in = 0, worst_over = 0, total_ms = 0, max_ms = 0;
  int miss = 0, max_hulls = 0;
  std::string worst_out_name, worst_in_name, worst_over_name;
  std::vector<double> ms;
  for (const Row& r : rows) {
    if (r.outside > worst_out) worst_out = r.outside, worst_out_name = r.name;
    if (r.buried > worst_in) worst_in = r.buried, worst_in_name = r.name;
    if (r.overhang > worst_over) worst_over = r.overhang, worst_over_name = r.name;
    miss += !r.ok;
    max_hulls = std::max(max_hulls, r.hulls);
    total_ms += r.load_ms;
    max_ms = std::max(max_ms, r.load_ms);
    ms.push_back(r.load_ms);
  }
  std::sort(ms.begin(), ms.end());
  std::printf(
      "== %s: %zu objects, %d miss the goal; worst outside %.2f%% (%s), buried %.2f%% (%s), "
      "overhang %.2f%% (%s); hulls <= %d; load CPU ms median %.0f, max %.0f\n",
      group.c_str(), rows.size(), miss, 100 * worst_out, worst_out_name.c_str(), 100 * worst_in,
      worst_in_name.c_str(), 100 * worst_over, worst_over_name.c_str(), max_hulls,
      ms[ms.size() / 2], max_ms);
}

// Thread CPU time, ms (the wall clock on a shared machine says more about the other jobs).
double CpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * t.tv_sec + 1e-6 * t.tv_nsec;
}

}  // namespace

int main(int argc, char** argv) {
  int procedural = 0;
  bool csv = false;
  ObjectLoadOptions load;
  std::vector<std::string> inputs;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--help") == 0 || std::strcmp(argv[i], "-h") == 0) {
      std::printf(
          "usage: hull_fit_bench [--procedural N] [--max-hulls N] [--csv] DIR_OR_MESH...\n"
          "  For every mesh in the folders (and N instances of each procedural category), the\n"
          "  collision hull count, the hull-fit shares (surface > 1 mm outside / inside, collision\n"
          "  surface > 1 mm off), the load CPU time and the mass; then per folder the worst case\n"
          "  and how many miss the goal (<= 1 %% each way).\n"
          "  --procedural N  N instances of each procedural category (default 0)\n"
          "  --max-hulls N   cap on the hulls per object (default: the loader's)\n"
          "  --csv           comma-separated rows instead of the table\n");
      return 0;
    }
    if (std::strcmp(argv[i], "--procedural") == 0 && i + 1 < argc) {
      procedural = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--max-hulls") == 0 && i + 1 < argc) {
      load.max_hulls = std::atoi(argv[++i]);
    } else if (std::strcmp(argv[i], "--csv") == 0) {
      csv = true;
    } else {
      inputs.push_back(argv[i]);
    }
  }
  if (!csv) {
    std::printf("%-28s %5s %4s  %7s %7s %7s  %5s %5s  %7s  %8s  %7s %7s %7s\n", "object", "hulls",
                "vmax", "out>1mm", "in>1mm", "ovr>1mm", "maxo", "maxi", "load cpu ms", "mass g",
                "V cm3", "union", "hull");
  }
  try {
    for (const std::string& input : inputs) {
      const std::vector<std::string> files =
          IsDir(input) ? MeshesIn(input) : std::vector<std::string>{input};
      std::vector<Row> rows;
      for (const std::string& f : files) {
        const double t0 = CpuMs();
        const ObjectAsset asset = LoadObjectMesh(f, load);
        const double ms = CpuMs() - t0;
        const std::string name = f.substr(f.find_last_of('/') + 1);
        rows.push_back(Measure(input, name, asset, ms));
        Print(rows.back(), csv);
      }
      if (!csv) Summary(input, rows);
    }
    for (const std::string& category :
         procedural > 0 ? ProceduralCategories() : std::vector<std::string>{}) {
      std::vector<Row> rows;
      for (int i = 0; i < procedural; ++i) {
        const std::string id = category + "_" + std::to_string(i);
        const ProceduralObject object = GenerateProceduralObject(
            category, DeriveSeed(7, {HashString(category), uint64_t(i)}), id);
        const double t0 = CpuMs();
        const ObjectAsset asset = ObjectFromParts(id, object.AllPieces(), 150.0, false);
        const double ms = CpuMs() - t0;
        rows.push_back(Measure(category, id, asset, ms));
        Print(rows.back(), csv);
      }
      if (!csv) Summary(category, rows);
    }
  } catch (const InputError& e) {
    std::fprintf(stderr, "hull_fit_bench: error: %s\n", e.what());
    return 2;
  }
  return 0;
}
