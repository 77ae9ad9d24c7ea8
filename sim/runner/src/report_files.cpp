#include "affordbench/runner/report_files.h"

#include <algorithm>
#include <cstdio>
#include <map>

#include "affordbench/core/pose.h"
#include "affordbench/core/robotiq_2f85.h"
#include "affordbench/sim/render.h"

namespace affordbench::runner {
namespace {

using metrics::AffordanceMapRecord;
using metrics::ObjectCloudRecord;
using metrics::TrialRecord;
using render::Rgb;

// Cloud colours of the pictures (the captions and legends name them).
constexpr Rgb kCloudGrey{178, 184, 194};
constexpr Rgb kPredicted{236, 104, 36};
constexpr Rgb kGtGraspRegion{64, 128, 222};
Rgb OutcomeRgb(const std::string& outcome) {
  const metrics::Rgb8 c = metrics::OutcomeColour(outcome);  // the report's charts use the same
  return {c.r, c.g, c.b};
}

std::vector<render::ColouredPoint> Colour(const ObjectCloudRecord& cloud,
                                          const std::vector<uint8_t>& mask, Rgb on) {
  std::vector<render::ColouredPoint> points(cloud.points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    points[i].p_O = cloud.points[i];
    points[i].colour = i < mask.size() && mask[i] ? on : kCloudGrey;
  }
  return points;
}

// Up to n trials, taking outcomes in turn so that failures are shown next to successes.
std::vector<const TrialRecord*> SampleTrials(const std::vector<const TrialRecord*>& trials, int n) {
  std::map<std::string, std::vector<const TrialRecord*>> by_outcome;
  for (const TrialRecord* t : trials) by_outcome[t->outcome].push_back(t);
  std::vector<const TrialRecord*> picked;
  for (size_t round = 0; static_cast<int>(picked.size()) < n; ++round) {
    bool any = false;
    for (const std::string& o : metrics::KnownOutcomes()) {
      auto it = by_outcome.find(o);
      if (it == by_outcome.end() || round >= it->second.size()) continue;
      any = true;
      if (static_cast<int>(picked.size()) < n) picked.push_back(it->second[round]);
    }
    if (!any) break;
  }
  return picked;
}

std::string Percent(double v) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.0f%%", 100 * v);
  return buf;
}

}  // namespace

std::vector<metrics::Picture> RenderReportPictures(const metrics::Report& report,
                                                   const ReportPictureOptions& o) {
  const metrics::ReportInputs& in = report.inputs;
  std::map<std::string, const ObjectCloudRecord*> clouds;
  for (const auto& c : in.clouds) clouds[c.object_id] = &c;
  std::map<std::pair<std::string, std::string>, const AffordanceMapRecord*> maps;
  // The pictures, like the report's main tables, show the first selection's poses and trials.
  const std::string& selection = report.selections.front();
  for (const auto& m : in.maps) {
    if (m.selection == selection) maps[{m.object_id, m.text}] = &m;
  }
  std::map<std::pair<std::string, std::string>, std::vector<const TrialRecord*>> trials;
  for (const auto& t : in.trials) {
    if (t.key.selection == selection) trials[{t.key.object_id, t.key.affordance}].push_back(&t);
  }

  std::vector<metrics::Picture> maps_pictures, grasp_pictures;
  int done = 0;
  for (const metrics::GroupStats& g : report.by_affordance) {
    if (done >= o.max_affordances) break;
    // The object with the most trials of this text that has a cloud and a map.
    const AffordanceMapRecord* map = nullptr;
    size_t best = 0;
    for (const auto& [key, list] : trials) {
      if (key.second != g.name || !clouds.count(key.first) || !maps.count(key)) continue;
      if (list.size() > best) best = list.size(), map = maps.at(key);
    }
    if (!map) continue;
    ++done;
    const ObjectCloudRecord& cloud = *clouds.at(map->object_id);
    const std::string title = map->object_id + " · " + map->text;
    const char* kind = metrics::AffordanceKindName(map->kind);

    render::Scene scene;
    scene.points = Colour(cloud, map->predicted, kPredicted);
    const size_t predicted = std::count(map->predicted.begin(), map->predicted.end(), 1);
    std::string caption = "orange: predicted region (" + std::to_string(predicted) + " of " +
                          std::to_string(cloud.points.size()) + " points); " + kind + " word";
    if (map->gt_region.size() == map->predicted.size() && !map->gt_region.empty()) {
      const auto c = metrics::CountConfusion({map->text, map->predicted, map->gt_region});
      const auto iou = metrics::ForegroundIou(c);
      caption += iou ? "; IoU with GT " + Percent(*iou) : "; GT region empty";
    }
    maps_pictures.push_back(
        {"Predicted affordance maps", title, caption,
         render::EncodePng(render::RenderScene(scene, o.width, o.height)),
         "Point clouds as the model saw them (object frame, z up); orange: "
         "points in the predicted region of the queried text, grey: the rest."});

    render::Scene grasps;
    grasps.points = Colour(cloud, map->gt_grasp_region, kGtGraspRegion);
    grasps.point_size_px = 5.0f;
    const auto& list = trials.at({map->object_id, map->text});
    const auto sample = SampleTrials(list, o.grasps_per_picture);
    std::map<std::string, int> shown;
    for (const TrialRecord* t : sample) {
      render::GripperGlyph glyph;
      glyph.X_OG = PoseFromXyzwXyz(t->X_OG, in.store_path);
      const double w = t->opening_after_close_m;
      glyph.opening_m = w > 0.0 && w <= robotiq_2f85::kStrokeM ? w : robotiq_2f85::kStrokeM;
      glyph.colour = OutcomeRgb(t->outcome);
      grasps.grippers.push_back(glyph);
      ++shown[t->outcome];
    }
    std::string caption_grasps =
        std::to_string(sample.size()) + " of " + std::to_string(list.size()) + " trials:";
    for (const std::string& outcome : metrics::KnownOutcomes()) {
      if (shown.count(outcome))
        caption_grasps += " " + outcome + " " + std::to_string(shown[outcome]);
    }
    grasp_pictures.push_back(
        {"Sample grasps", title, caption_grasps,
         render::EncodePng(render::RenderScene(grasps, o.width, o.height)),
         "The 2F-85 drawn at each trial's pose X_OG (palm, fingers and pads as boxes, housing as a "
         "stem), coloured by outcome: green success, orange slipped, grey empty, red "
         "collision_at_spawn, purple unstable. Blue points: the ground-truth grasp region."});
  }
  maps_pictures.insert(maps_pictures.end(), grasp_pictures.begin(), grasp_pictures.end());
  return maps_pictures;
}

void WriteRunReport(const metrics::Report& report, const std::string& out_dir,
                    const ReportPictureOptions& options) {
  std::vector<metrics::Picture> pictures;
  if (options.pictures) pictures = RenderReportPictures(report, options);
  metrics::WriteReport(report, pictures, out_dir);
}

}  // namespace affordbench::runner
