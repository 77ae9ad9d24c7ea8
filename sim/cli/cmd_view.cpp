// `affordbench view MESH`: the partial cloud a RealSense D435 would see of a mesh (the virtual
// depth camera of sim/src/render, README "Depth camera"), written as a PLY any viewer opens.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <string>

#include "affordbench/core/cloud.h"
#include "affordbench/core/error.h"
#include "affordbench/core/pose.h"
#include "affordbench/sim/depth_camera.h"
#include "commands.h"

namespace affordbench::cli {

void AddViewCommand(CLI::App& app, int& exit_code) {
  struct ViewOptions {
    std::string mesh, out, labels, x_oc;
    MeshFlags flags;
    double azimuth_deg = 0, elevation_deg = 30, distance_m = 0.5;
    bool noise = false;
    uint64_t seed = 0;
    int points = 2048;
    bool json = false;
  };
  auto opt = std::make_shared<ViewOptions>();
  CLI::App* cmd = app.add_subcommand(
      "view",
      "Write the partial cloud a RealSense D435 depth camera (640 x 480, fx = fy = 385 px, "
      "principal point at the centre) sees of a mesh: the mesh's depth rendered headless, "
      "optionally with the sensor's noise (depth-proportional Gaussian, 0.2 % of the depth, and "
      "half of the occluding-edge pixels dropped; seeded), back-projected into the mesh's frame O "
      "and thinned to --points with a 1 mm voxel grid and farthest-point sampling (filled by "
      "draws with replacement when fewer are seen). The camera orbits the centre of the mesh's "
      "bounds (azimuth about +z from +x, elevation above the xy plane, image up towards +z), or "
      "sits at --x-oc. Writes a binary PLY (CloudCompare, Open3D, MeshLab), labelled by the "
      "nearest point of --labels when given. Exit 2 on bad input, including a view that sees "
      "no point of the object.");
  cmd->add_option("mesh", opt->mesh, "mesh file (OBJ, STL, PLY, GLB, ...)")->required();
  cmd->add_option("--azimuth", opt->azimuth_deg, "degrees about +z of O, from +x (default 0)");
  cmd->add_option("--elevation", opt->elevation_deg,
                  "degrees above the xy plane of O, -90..90 (default 30)");
  cmd->add_option("--distance", opt->distance_m,
                  "metres from the centre of the mesh's bounds to the camera (default 0.5)");
  cmd->add_option("--x-oc", opt->x_oc,
                  "the camera pose X_OC instead of the orbit: \"qx qy qz qw tx ty tz\" (scalar "
                  "last, metres; C: +z optical axis, +x image right, +y image down)");
  cmd->add_flag("--noise", opt->noise, "apply the D435 noise model (seeded by --seed)");
  cmd->add_option("--seed", opt->seed, "seed of the noise and of the refill draws (default 0)");
  cmd->add_option("--points", opt->points, "points in the cloud (default 2048, the engine's)");
  cmd->add_option("--labels", opt->labels,
                  "a labelled PLY cloud in the file's frame: the partial cloud's labels come "
                  "from its nearest point");
  cmd->add_option("--out", opt->out, "the PLY file to write")->required();
  cmd->add_flag("--json", opt->json, "print one JSON object instead of the summary");
  cmd->add_option("--scale", opt->flags.scale,
                  "the file's unit: m, cm, mm, in, or a factor to metres (default 1)");
  cmd->add_option("--up", opt->flags.up,
                  "the file's up axis: z (default), y, x, -z, -y, -x (the mesh and --labels are "
                  "rotated to z-up)");
  cmd->callback([opt, &exit_code]() {
    if (opt->points < 1 || opt->points > 1000000) {
      throw InputError("--points", "", "expected 1..1000000 points");
    }
    if (!(opt->distance_m > 0) || !std::isfinite(opt->distance_m)) {
      throw InputError("--distance", "", "expected a positive distance in metres");
    }
    if (!(opt->elevation_deg >= -90 && opt->elevation_deg <= 90) ||
        !std::isfinite(opt->azimuth_deg)) {
      throw InputError("--elevation", "",
                       "expected an elevation in [-90, 90] degrees and a finite azimuth");
    }
    ObjectLoadOptions load = LoadOptionsFromFlags(opt->flags);
    load.decomposition = "hull";  // only the surface is rendered
    const ObjectAsset asset = LoadObjectMesh(opt->mesh, load);
    render::PartialViewOptions view;
    view.n_points = static_cast<size_t>(opt->points);
    view.pose.azimuth_deg = opt->azimuth_deg;
    view.pose.elevation_deg = opt->elevation_deg;
    view.pose.distance_m = opt->distance_m;
    char name[200];
    std::snprintf(name, sizeof(name), "%s view (azimuth %g deg, elevation %g deg, distance %g m)",
                  opt->mesh.c_str(), opt->azimuth_deg, opt->elevation_deg, opt->distance_m);
    view.where = name;
    if (!opt->x_oc.empty()) {
      view.pose.X_OC = PoseFromXyzwXyz(ParsePose7(opt->x_oc, "--x-oc"), "--x-oc");
      view.where = opt->mesh + " view (--x-oc " + opt->x_oc + ")";
    }
    view.noise.enabled = opt->noise;
    view.noise.seed = opt->seed;
    view.seed = opt->seed;
    const render::PartialView partial = render::RenderPartialView(asset.mesh, view);
    LabelledCloud cloud;
    if (!opt->labels.empty()) {
      LabelledCloud labelled = ReadCloudPly(opt->labels);
      const Eigen::Matrix3f R_OF = asset.R_OF.cast<float>();
      for (Eigen::Vector3f& p : labelled.points) p = R_OF * p;
      cloud = render::TransferLabels(labelled, partial.points);
    } else {
      cloud.points = partial.points;
    }
    WriteCloudPly(opt->out, cloud);
    const Eigen::Vector3d t = partial.X_OC.translation();
    if (opt->json) {
      nlohmann::json j = {{"mesh", opt->mesh},
                          {"out", opt->out},
                          {"points", cloud.size()},
                          {"seen_points", partial.seen_points},
                          {"distinct_points", partial.distinct_points},
                          {"noise", opt->noise},
                          {"camera_O", {t.x(), t.y(), t.z()}},
                          {"labelled_affordances", cloud.affordances.size()},
                          {"render_ms", partial.render_ms}};
      std::printf("%s\n", j.dump(2).c_str());
    } else {
      std::printf("view:    camera at (%.3f, %.3f, %.3f) m in O, D435 640x480 fx=fy=385 px%s\n",
                  t.x(), t.y(), t.z(), opt->noise ? ", noise on" : "");
      std::printf("seen:    %lld points on the object (%lld distinct after thinning%s)\n",
                  static_cast<long long>(partial.seen_points),
                  static_cast<long long>(partial.distinct_points),
                  partial.distinct_points < opt->points ? ", refilled with replacement" : "");
      std::printf("wrote:   %s (%zu points%s), %.0f ms\n", opt->out.c_str(), cloud.size(),
                  cloud.affordances.empty() ? "" : ", labelled", partial.render_ms);
    }
    exit_code = kExitOk;
  });
}

}  // namespace affordbench::cli
