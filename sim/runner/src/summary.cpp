// Stage: the per-affordance rows of a stored run, from its report.
#include <map>

#include "affordbench/metrics/report.h"
#include "affordbench/runner/stages.h"

namespace affordbench::runner {

namespace {

AffordanceRow RowOf(const metrics::Report& report, const metrics::GroupStats& g,
                    const std::string& selection) {
  AffordanceRow row;
  row.selection = selection;
  row.text = g.name;
  row.kind = g.kind;
  row.trials = g.trials;
  row.successes = g.success.k;
  row.consistent = g.consistent_success.k;
  row.success_lo = g.success.lo;
  row.success_hi = g.success.hi;
  row.consistent_lo = g.consistent_success.lo;
  row.consistent_hi = g.consistent_success.hi;
  row.function_trials = g.function_trials;
  row.function_tested = g.functional_success.n;
  row.functional = g.functional_success.k;
  row.functional_lo = g.functional_success.lo;
  row.functional_hi = g.functional_success.hi;
  for (const auto& [verdict, count] : g.functional_outcomes) {
    row.functional_outcomes[verdict] = count;
  }
  const auto text_metrics = report.affordance.per_text.find(g.name);
  if (text_metrics != report.affordance.per_text.end() && text_metrics->second.iou) {
    row.map_iou = *text_metrics->second.iou;
  }
  return row;
}

}  // namespace

std::vector<AffordanceRow> SummariseRun(const metrics::Report& report) {
  std::vector<AffordanceRow> rows;
  if (!report.multi_selection()) {
    for (const metrics::GroupStats& g : report.by_affordance) {
      rows.push_back(RowOf(report, g, report.selections.front()));
    }
    return rows;
  }
  // Several selections: per affordance one row per selection, next to each other.
  std::map<std::string, std::vector<AffordanceRow>> by_text;
  for (const metrics::SelectionReport& sr : report.by_selection) {
    for (const metrics::GroupStats& g : sr.by_affordance) {
      by_text[g.name].push_back(RowOf(report, g, sr.selection));
    }
  }
  for (auto& [text, selection_rows] : by_text) {
    rows.insert(rows.end(), selection_rows.begin(), selection_rows.end());
  }
  return rows;
}

std::vector<ViewRow> SummariseViews(const metrics::Report& report) {
  std::vector<ViewRow> rows;
  for (const metrics::ViewStats& v : report.by_view) {
    ViewRow row;
    row.view = v.view;
    row.objects = v.objects;
    row.trials = v.stats.trials;
    row.successes = v.stats.success.k;
    row.consistent = v.stats.consistent_success.k;
    row.success_lo = v.stats.success.lo;
    row.success_hi = v.stats.success.hi;
    row.consistent_lo = v.stats.consistent_success.lo;
    row.consistent_hi = v.stats.consistent_success.hi;
    if (v.affordance.miou_texts) row.map_iou = *v.affordance.miou_texts;
    row.has_drop = v.success_drop.has_value();
    row.success_drop = v.success_drop.value_or(0);
    row.seen_points_median = v.seen_points_median.value_or(-1);
    row.render_ms_median = v.render_ms_median.value_or(-1);
    rows.push_back(row);
  }
  return rows;
}

}  // namespace affordbench::runner
