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

}  // namespace affordbench::runner
