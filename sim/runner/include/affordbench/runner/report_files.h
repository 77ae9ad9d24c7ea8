// A run's report on disk: metrics' report writers (report.json, trials.csv, summary.md,
// report.html) with the pictures sim's offscreen renderer draws for it (the cloud coloured by
// the predicted map; 2F-85 glyphs at sample trials' poses on the ground-truth grasp region).
// Used by RunScenario at the end of a run and by `affordbench report`.
#pragma once

#include <string>
#include <vector>

#include "affordbench/metrics/report.h"

namespace affordbench::runner {

struct ReportPictureOptions {
  bool pictures = true;        // false: no OSMesa rendering (the HTML says so)
  int max_affordances = 12;    // affordances that get pictures
  int grasps_per_picture = 5;  // glyphs drawn per grasp picture
  int width = 400;             // pixels
  int height = 300;
};

/// Per affordance (up to max_affordances), on the object with the most trials of that text: the
/// predicted-map picture, then the sample-grasps picture (outcomes taken in turn).
std::vector<metrics::Picture> RenderReportPictures(const metrics::Report& report,
                                                   const ReportPictureOptions& options);

/// Writes DIR/{report.json,trials.csv,summary.md,report.html} for a computed report (created if
/// missing; each file atomic, all rendered before any is written).
void WriteRunReport(const metrics::Report& report, const std::string& out_dir,
                    const ReportPictureOptions& options = {});

}  // namespace affordbench::runner
