// Report writers: report.json, trials.csv, summary.md and a self-contained report.html
// (inline CSS, inline SVG charts, embedded PNG pictures; no network). Pictures are inputs:
// the renderer lives in sim/ and the `affordbench report` command composes the two.
#pragma once

#include <optional>
#include <set>
#include <string>
#include <vector>

#include "affordbench/metrics/affordance_metrics.h"
#include "affordbench/metrics/grasp_stats.h"
#include "affordbench/metrics/pose_metrics.h"
#include "affordbench/metrics/records.h"
#include "affordbench/metrics/store.h"

namespace affordbench::metrics {

/// report.json's "version": 2 replaced affordance_metrics.miou (pair-weighted) by miou_texts (the
/// paper's mean over texts) and miou_pairs; 3 adds "views" (runs with a partial view only).
inline constexpr int kReportFormatVersion = 3;

/// Everything a report is computed from (one run of a store).
struct ReportInputs {
  std::string store_path;
  StoredRun run;
  std::vector<TrialRecord> trials;
  std::vector<ObjectCloudRecord> clouds;
  std::vector<AffordanceMapRecord> maps;
  std::vector<ObjectCheckRecord> object_checks;      // empty for runs stored before schema 2
  std::vector<DetectionTimeRecord> detection_times;  // empty for runs stored before schema 7
  std::vector<ObjectViewRecord> views;               // partial views (schema v8); none: all full
};

/// One view's figures (the report's "Per view" table): its trials, their categories, its maps'
/// IoU, what the camera saw. `success_drop` is the run's full-view success minus this view's, in
/// rate (positive: worse behind the camera), when the run has a full view.
struct ViewStats {
  std::string view;  // "full", a view's name, or "partial (pooled)"
  int64_t objects = 0;
  GroupStats stats;
  std::vector<GroupStats> by_category;
  AffordanceMetrics affordance;
  std::optional<double> seen_points_median;  // partial views only
  std::optional<double> render_ms_median;
  std::optional<double> success_drop;
  std::optional<double> consistent_drop;
};

/// One pose selection of a run (raw, evaluator): its trials' rates, its poses' metrics and its
/// detection cost.
struct SelectionReport {
  std::string selection;
  GroupStats overall;
  std::vector<GroupStats> by_affordance;
  std::vector<GroupStats> by_category;
  PoseMetrics poses;                       // GT vs this selection's poses
  std::optional<double> detect_ms_median;  // engine wall time per object (nullopt: not stored)
  int64_t objects_detected = 0;
  // Evaluator only (0 / nullopt for raw): candidates drawn, dropped by the cloud-collision
  // filter, returned poses that still collide (fill-ups), mean evaluator score of those returned.
  int64_t candidates = 0, collision_dropped = 0, returned_colliding = 0;
  std::optional<double> mean_pose_score;
};
/// Reads run `run_name` (empty: the latest run) from the store, read-only.
ReportInputs LoadReportInputs(const std::string& store_path, const std::string& run_name = "");

/// Not copyable: `checked` points into `inputs.trials`, so a copy would point into the original
/// (moving keeps the trials where they are).
struct Report {
  Report() = default;
  Report(Report&&) = default;
  Report& operator=(Report&&) = default;
  Report(const Report&) = delete;
  Report& operator=(const Report&) = delete;

  ReportInputs inputs;
  std::vector<CheckedTrial> checked;  // one per trial, pointing into inputs.trials
  GroupStats overall;
  std::vector<GroupStats> by_affordance;
  std::vector<GroupStats> by_category;
  std::vector<GroupStats> by_object;
  AffordanceMetrics affordance;  // predicted vs GT region, over the stored maps
  PoseMetrics poses;             // GT vs sampled poses, over the stored maps
  /// Function words whose labels give no separate grasp region (grasp region = region, as a 3DAP
  /// import has): their consistent success means both pads on the word's own region.
  std::set<std::string> grasp_region_is_region;
  /// The run had function-v1 enabled (its trials carry a function test): the reports show the
  /// third rate, functional success, and why functional tests failed. Off: the reports are
  /// exactly what they were before function-v1 existed.
  bool function_enabled = false;
  /// Per view (full first, then the partial views by name, then the pooled partial views when
  /// there are several): empty unless the run has a partial view, so a full-cloud run's reports
  /// are exactly what they were.
  std::vector<ViewStats> by_view;
  /// The run's pose selections (RunInfo::selections). With more than one, the tables above are
  /// the first selection's, and the reports add the selections side by side (by_selection).
  std::vector<std::string> selections = {kSelectionRaw};
  std::vector<SelectionReport> by_selection;  // one per selection, in the run's order
  bool multi_selection() const { return selections.size() > 1; }
};
Report ComputeReport(ReportInputs inputs);

/// A picture to embed (PNG bytes), shown under its group's heading.
struct Picture {
  std::string group;    // e.g. "Predicted affordance maps", "Sample grasps"
  std::string title;    // e.g. "mug_003 · grasp the handle"
  std::string caption;  // legend text
  std::string png;      // PNG file content
  std::string legend;   // shown once under the group heading (first non-empty in the group)
};

std::string ReportJson(const Report& report);
std::string TrialsCsv(const Report& report);
std::string SummaryMarkdown(const Report& report);
std::string ReportHtml(const Report& report, const std::vector<Picture>& pictures);

/// Writes the four files into `out_dir` (created if missing), each atomically.
void WriteReport(const Report& report, const std::vector<Picture>& pictures,
                 const std::string& out_dir);

std::string Base64Encode(const std::string& bytes);
std::string HtmlEscape(const std::string& text);

}  // namespace affordbench::metrics
