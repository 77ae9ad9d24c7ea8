#include "affordbench/metrics/report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <tuple>

#include "affordbench/core/error.h"
#include "affordbench/core/files.h"
#include "affordbench/core/stats.h"

namespace affordbench::metrics {
namespace {

using nlohmann::json;

json Opt(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}
std::string Percent(const std::optional<double>& v) {
  return v ? Fixed(100.0 * *v, 1) + "%" : "n/a";
}
std::string Number(const std::optional<double>& v, int digits = 3) {
  return v ? Fixed(*v, digits) : "n/a";
}
std::string Interval(const Proportion& p) {
  return "[" + Fixed(100.0 * p.lo, 1) + ", " + Fixed(100.0 * p.hi, 1) + "]";
}

json ProportionJson(const Proportion& p) {
  return {{"k", p.k}, {"n", p.n}, {"rate", Opt(p.rate)}, {"wilson95", {p.lo, p.hi}}};
}

json GroupJson(const GroupStats& g, const char* name_key, bool function) {
  json j;
  j[name_key] = g.name;
  if (std::string(name_key) == "text") j["kind"] = g.kind;
  j["trials"] = g.trials;
  j["success_rate"] = Opt(g.success.rate);
  j["success_wilson95"] = {g.success.lo, g.success.hi};
  j["consistent_success_rate"] = Opt(g.consistent_success.rate);
  j["consistent_success_wilson95"] = {g.consistent_success.lo, g.consistent_success.hi};
  j["contact_in_pred"] = Opt(g.contact_in_pred);
  j["contact_in_gt"] = Opt(g.contact_in_gt);
  j["contact_agreement"] = Opt(g.contact_agreement);
  j["both_pads_in_gt"] = ProportionJson(g.both_pads_in_gt);
  j["both_pads_in_pred"] = ProportionJson(g.both_pads_in_pred);
  j["trials_with_contacts"] = g.trials_with_contacts;
  j["outcomes"] = g.outcomes;
  if (function) {  // function-v1 runs only: older reports keep their keys
    j["functional_success_rate"] = Opt(g.functional_success.rate);
    j["functional_success_wilson95"] = {g.functional_success.lo, g.functional_success.hi};
    j["functional_tested"] = g.functional_success.n;
    j["functional_outcomes"] = g.functional_outcomes;
  }
  return j;
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"') out += '"';
    out += c;
  }
  return out + "\"";
}

std::string CsvOpt(const std::optional<double>& v) { return v ? Fixed(*v, 6) : ""; }

std::string MdEscape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '|') out += '\\';
    out += c;
  }
  return out;
}

// An outcome's colour (shared with the rendered pictures) as CSS.
std::string OutcomeColourCss(const std::string& outcome) {
  const Rgb8 c = OutcomeColour(outcome);
  char buffer[8];
  std::snprintf(buffer, sizeof(buffer), "#%02x%02x%02x", c.r, c.g, c.b);
  return buffer;
}

// Horizontal bars: success rate with its Wilson interval, and affordance-consistent success.
// With `function` (function-v1 runs), a third bar: functional success.
std::string RateChartSvg(const std::vector<GroupStats>& groups, bool function = false) {
  const int label_w = 200, bar_w = 620, top = 28, right = 80;
  const int row_h = function ? 44 : 34;
  const int width = label_w + bar_w + right;
  const int height = top + row_h * static_cast<int>(groups.size()) + 24;
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' class='chart' width='" << width << "' height='"
    << height << "' viewBox='0 0 " << width << ' ' << height << "' role='img'>";
  for (int t = 0; t <= 4; ++t) {  // grid at 0, 25, 50, 75, 100 %
    const double x = label_w + bar_w * t / 4.0;
    s << "<line x1='" << x << "' y1='" << top - 6 << "' x2='" << x << "' y2='" << height - 20
      << "' class='grid'/><text x='" << x << "' y='" << height - 6
      << "' class='tick' text-anchor='middle'>" << t * 25 << "%</text>";
  }
  s << "<rect x='" << label_w << "' y='6' width='12' height='10' fill='#3b6fb6'/><text x='"
    << label_w + 16 << "' y='15' class='tick'>success (Wilson 95%)</text><rect x='" << label_w + 170
    << "' y='6' width='12' height='10' fill='#9cc3e6'/><text x='" << label_w + 186
    << "' y='15' class='tick'>affordance-consistent success</text>";
  if (function) {
    s << "<rect x='" << label_w + 390 << "' y='6' width='12' height='10' fill='#2e9e44'/><text x='"
      << label_w + 406 << "' y='15' class='tick'>functional success (function-v1)</text>";
  }
  for (size_t i = 0; i < groups.size(); ++i) {
    const GroupStats& g = groups[i];
    const double y = top + row_h * static_cast<double>(i);
    const double rate = g.success.rate.value_or(0), cons = g.consistent_success.rate.value_or(0);
    s << "<text x='" << label_w - 8 << "' y='" << y + 17 << "' class='label' text-anchor='end'>"
      << HtmlEscape(g.name) << "</text>";
    s << "<rect x='" << label_w << "' y='" << y + 3 << "' width='" << bar_w * rate
      << "' height='13' fill='#3b6fb6'><title>" << HtmlEscape(g.name) << ": success "
      << Percent(g.success.rate) << ' ' << Interval(g.success) << ", n=" << g.trials
      << "</title></rect>";
    s << "<rect x='" << label_w << "' y='" << y + 18 << "' width='" << bar_w * cons
      << "' height='9' fill='#9cc3e6'><title>consistent " << Percent(g.consistent_success.rate)
      << "</title></rect>";
    if (function && g.functional_success.n > 0) {
      s << "<rect x='" << label_w << "' y='" << y + 29 << "' width='"
        << bar_w * g.functional_success.rate.value_or(0)
        << "' height='9' fill='#2e9e44'><title>functional " << Percent(g.functional_success.rate)
        << ' ' << Interval(g.functional_success) << ", n=" << g.functional_success.n
        << "</title></rect>";
    }
    const double lo = label_w + bar_w * g.success.lo, hi = label_w + bar_w * g.success.hi;
    s << "<line x1='" << lo << "' y1='" << y + 9.5 << "' x2='" << hi << "' y2='" << y + 9.5
      << "' class='ci'/><line x1='" << lo << "' y1='" << y + 5 << "' x2='" << lo << "' y2='"
      << y + 14 << "' class='ci'/><line x1='" << hi << "' y1='" << y + 5 << "' x2='" << hi
      << "' y2='" << y + 14 << "' class='ci'/>";
    s << "<text x='" << label_w + bar_w + 8 << "' y='" << y + 14 << "' class='value'>"
      << Percent(g.success.rate) << "</text><text x='" << label_w + bar_w + 8 << "' y='" << y + 27
      << "' class='tick'>n=" << g.trials << "</text>";
  }
  s << "</svg>";
  return s.str();
}

// One stacked bar per group: the share of each outcome.
std::string OutcomeChartSvg(const std::vector<GroupStats>& groups) {
  const int label_w = 200, bar_w = 620, row_h = 24, top = 30;
  const int width = label_w + bar_w + 70;
  const int height = top + row_h * static_cast<int>(groups.size()) + 8;
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' class='chart' width='" << width << "' height='"
    << height << "' viewBox='0 0 " << width << ' ' << height << "' role='img'>";
  double lx = label_w;
  for (const std::string& o : KnownOutcomes()) {
    s << "<rect x='" << lx << "' y='6' width='12' height='10' fill='" << OutcomeColourCss(o)
      << "'/><text x='" << lx + 16 << "' y='15' class='tick'>" << o << "</text>";
    lx += 30 + 7.0 * static_cast<double>(o.size());
  }
  for (size_t i = 0; i < groups.size(); ++i) {
    const GroupStats& g = groups[i];
    const double y = top + row_h * static_cast<double>(i);
    s << "<text x='" << label_w - 8 << "' y='" << y + 13 << "' class='label' text-anchor='end'>"
      << HtmlEscape(g.name) << "</text>";
    double x = label_w;
    for (const std::string& outcome : KnownOutcomes()) {
      auto found = g.outcomes.find(outcome);
      const int64_t count = found == g.outcomes.end() ? 0 : found->second;
      if (count == 0 || g.trials == 0) continue;
      const double w = bar_w * static_cast<double>(count) / static_cast<double>(g.trials);
      s << "<rect x='" << x << "' y='" << y + 2 << "' width='" << w << "' height='15' fill='"
        << OutcomeColourCss(outcome) << "'><title>" << HtmlEscape(g.name) << ": " << outcome << ' '
        << count << '/' << g.trials << "</title></rect>";
      x += w;
    }
    s << "<text x='" << label_w + bar_w + 8 << "' y='" << y + 14 << "' class='tick'>n=" << g.trials
      << "</text>";
  }
  s << "</svg>";
  return s.str();
}

// A functional verdict's colour (function-v1 charts).
std::string FunctionalColourCss(const std::string& verdict) {
  if (verdict == kFunctionalPass) return "#2e9e44";
  if (verdict == kFunctionalFailDropped) return "#f0a020";
  if (verdict == kFunctionalFailObstructed) return "#d6423a";
  if (verdict == kFunctionalFailOffRegion) return "#5b8fd0";
  return "#78808f";  // not_tested
}

// One stacked bar per group with a functional test: the share of each functional verdict.
std::string FunctionalChartSvg(const std::vector<GroupStats>& groups) {
  std::vector<const GroupStats*> rows;
  for (const GroupStats& g : groups) {
    if (g.functional_success.n > 0) rows.push_back(&g);
  }
  const int label_w = 200, bar_w = 620, row_h = 24, top = 30;
  const int width = label_w + bar_w + 70;
  const int height = top + row_h * static_cast<int>(rows.size()) + 8;
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' class='chart' width='" << width << "' height='"
    << height << "' viewBox='0 0 " << width << ' ' << height << "' role='img'>";
  double lx = label_w;
  for (const std::string& v : KnownFunctionalVerdicts()) {
    s << "<rect x='" << lx << "' y='6' width='12' height='10' fill='" << FunctionalColourCss(v)
      << "'/><text x='" << lx + 16 << "' y='15' class='tick'>" << v << "</text>";
    lx += 30 + 7.0 * static_cast<double>(v.size());
  }
  for (size_t i = 0; i < rows.size(); ++i) {
    const GroupStats& g = *rows[i];
    const int64_t n = g.functional_success.n;
    const double y = top + row_h * static_cast<double>(i);
    s << "<text x='" << label_w - 8 << "' y='" << y + 13 << "' class='label' text-anchor='end'>"
      << HtmlEscape(g.name) << "</text>";
    double x = label_w;
    for (const std::string& v : KnownFunctionalVerdicts()) {
      const auto found = g.functional_outcomes.find(v);
      const int64_t count = found == g.functional_outcomes.end() ? 0 : found->second;
      if (count == 0) continue;
      const double w = bar_w * static_cast<double>(count) / static_cast<double>(n);
      s << "<rect x='" << x << "' y='" << y + 2 << "' width='" << w << "' height='15' fill='"
        << FunctionalColourCss(v) << "'><title>" << HtmlEscape(g.name) << ": " << v << ' ' << count
        << '/' << n << "</title></rect>";
      x += w;
    }
    s << "<text x='" << label_w + bar_w + 8 << "' y='" << y + 14 << "' class='tick'>n=" << n
      << "</text>";
  }
  s << "</svg>";
  return s.str();
}

std::string GroupTableHtml(const std::vector<GroupStats>& groups, const std::string& first_col,
                           bool with_kind, bool function = false) {
  static const std::map<std::string, std::string> kShort = {{kOutcomeSuccess, "succ."},
                                                            {kOutcomeSlipped, "slip."},
                                                            {kOutcomeEmpty, "empty"},
                                                            {kOutcomeCollisionAtSpawn, "coll."},
                                                            {kOutcomeUnstable, "unst."}};
  std::ostringstream h;
  h << "<div class='scroll'><table><thead><tr><th>" << first_col << "</th>";
  if (with_kind) h << "<th>kind</th>";
  h << "<th>trials</th><th>success <span class='ci'>[95%]</span></th>"
       "<th>consistent success <span class='ci'>[95%]</span></th>";
  if (function) {
    h << "<th title='function-v1: the grasp lets the object do what the text asks'>functional "
         "success <span class='ci'>[95%]</span></th>";
  }
  h << "<th title='impulse-weighted share of contacts inside the predicted region'>in pred.</th>"
       "<th title='impulse-weighted share of contacts inside the ground-truth grasp region'>in GT "
       "grasp</th>"
       "<th title='share of matched contacts where predicted and GT region agree'>agree</th>";
  for (const std::string& o : KnownOutcomes()) {
    auto it = kShort.find(o);
    h << "<th class='o' title='" << o << "'><i class='sw' style='background:" << OutcomeColourCss(o)
      << "'></i>" << (it == kShort.end() ? o : it->second) << "</th>";
  }
  h << "</tr></thead><tbody>";
  for (const GroupStats& g : groups) {
    h << "<tr><td class='name'>" << HtmlEscape(g.name) << "</td><td>";
    if (with_kind) h << g.kind << "</td><td>";
    h << g.trials << "</td><td>" << Percent(g.success.rate) << " <span class='ci'>"
      << Interval(g.success) << "</span></td><td>" << Percent(g.consistent_success.rate)
      << " <span class='ci'>" << Interval(g.consistent_success) << "</span></td><td>";
    if (function) {
      if (g.functional_success.n > 0) {
        h << Percent(g.functional_success.rate) << " <span class='ci'>"
          << Interval(g.functional_success) << "</span>";
      } else {
        h << "<span class='ci'>no test</span>";
      }
      h << "</td><td>";
    }
    h << Percent(g.contact_in_pred) << "</td><td>" << Percent(g.contact_in_gt) << "</td><td>"
      << Percent(g.contact_agreement) << "</td>";
    for (const std::string& o : KnownOutcomes()) {
      auto it = g.outcomes.find(o);
      h << "<td class='o'>" << (it == g.outcomes.end() ? 0 : it->second) << "</td>";
    }
    h << "</tr>";
  }
  h << "</tbody></table></div>";
  return h.str();
}

json ObjectCheckJson(const ObjectCheckRecord& c) {
  json notes = json::array();
  for (const ObjectNoteRecord& n : c.notes) {
    notes.push_back({{"level", n.level}, {"code", n.code}, {"message", n.message}});
  }
  return {{"object", c.object_id},
          {"source", c.source},
          {"scale", c.scale},
          {"up", c.up},
          {"extent_m", c.extent_m},
          {"mass_kg", c.mass_kg},
          {"mass_model", c.mass_model},
          {"hulls", c.hulls},
          {"samples", c.samples},
          {"tolerance_m", c.tolerance_m},
          {"outside_share", c.outside_share},
          {"buried_share", c.buried_share},
          {"overhang_share", c.overhang_share},
          {"max_outside_m", c.max_outside_m},
          {"max_buried_m", c.max_buried_m},
          {"max_overhang_m", c.max_overhang_m},
          {"meets_goal", c.meets_goal},
          {"load_ms", c.load_ms},
          {"notes", notes}};
}

int ObjectsWithWarnings(const std::vector<ObjectCheckRecord>& checks) {
  return static_cast<int>(std::count_if(
      checks.begin(), checks.end(), [](const ObjectCheckRecord& c) { return c.warnings() > 0; }));
}

std::string Share(double share) { return Fixed(100.0 * share, 2) + "%"; }

constexpr const char* kCss = R"CSS(
*{box-sizing:border-box}
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;color:#1d2330;background:#f4f6f9;margin:0}
header{background:#1f3552;color:#fff;padding:18px 32px}
header h1{margin:0 0 4px;font-size:22px}
header .meta{color:#c9d5e6;font-size:12.5px}
main{padding:8px 32px 40px;max-width:1180px}
section{background:#fff;border:1px solid #dde3ea;border-radius:8px;padding:14px 18px;margin:16px 0}
h2{font-size:17px;margin:2px 0 10px;color:#1f3552}
h3{font-size:14px;margin:14px 0 6px}
p.note{color:#5a6475;font-size:12.5px;margin:6px 0}
.cards{display:flex;gap:12px;flex-wrap:wrap}
.card{flex:1 1 150px;background:#f7f9fc;border:1px solid #e1e6ee;border-radius:6px;padding:10px 12px}
.card .v{font-size:22px;font-weight:600}
.card .l{color:#5a6475;font-size:12px}
table{border-collapse:collapse;width:100%;font-size:12.5px;margin:6px 0}
th,td{border-bottom:1px solid #e6eaf0;padding:5px 7px;text-align:right;white-space:nowrap}
th{background:#f0f3f8;font-weight:600;color:#384255}
td.name,th:first-child,th.l{text-align:left}
.ci{color:#6b7585;font-weight:400}
.scroll{overflow-x:auto}
i.sw{display:inline-block;width:9px;height:9px;border-radius:2px;margin-right:3px}
th.o,td.o{color:#5a6475}
tbody tr:hover{background:#f7faff}
.chart text.label{font-size:12.5px;fill:#1d2330}
.chart text.tick{font-size:11px;fill:#5a6475}
.chart text.value{font-size:12px;font-weight:600;fill:#1d2330}
.chart line.grid{stroke:#e6eaf0}
.chart line.ci{stroke:#1d2330;stroke-width:1.3}
.pics{display:grid;grid-template-columns:repeat(auto-fill,minmax(300px,1fr));gap:12px}
figure{margin:0;background:#f7f9fc;border:1px solid #e1e6ee;border-radius:6px;padding:6px}
figure img{display:block;width:100%;border-radius:4px}
figcaption{font-size:12px;color:#384255;margin-top:4px}
figcaption b{display:block;color:#1d2330}
.tag{display:inline-block;font-size:11px;border-radius:3px;padding:0 5px;margin-left:4px;background:#e7edf6;color:#1f3552}
details summary{cursor:pointer;color:#1f3552;font-weight:600}
tr.warn td{background:#fff4e5}
ul.warnings li{margin:3px 0;font-size:12.5px}
)CSS";

}  // namespace

std::string Base64Encode(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v =
        (uint8_t(bytes[i]) << 16) | (uint8_t(bytes[i + 1]) << 8) | uint8_t(bytes[i + 2]);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < bytes.size()) {
    uint32_t v = uint8_t(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= uint8_t(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string HtmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

ReportInputs LoadReportInputs(const std::string& store_path, const std::string& run_name) {
  ResultsStore store(store_path, ResultsStore::Mode::kReadOnly);
  ReportInputs in;
  in.store_path = store_path;
  in.run = store.FindRun(run_name);
  in.trials = store.LoadTrials(in.run.id);
  in.clouds = store.LoadObjectClouds(in.run.id);
  in.maps = store.LoadAffordanceMaps(in.run.id);
  in.object_checks = store.LoadObjectChecks(in.run.id);
  in.views = store.LoadObjectViews(in.run.id);
  in.detection_times = store.LoadDetectionTimes(in.run.id);
  return in;
}

Report ComputeReport(ReportInputs inputs) {
  Report r;
  r.inputs = std::move(inputs);
  const ReportInputs& in = r.inputs;
  std::map<std::string, std::unique_ptr<CloudIndex>> index;
  for (const ObjectCloudRecord& c : in.clouds)
    index[c.object_id] = std::make_unique<CloudIndex>(c.points);
  // By (object, text, selection): each selection's trials are checked against its own map.
  std::map<std::tuple<std::string, std::string, std::string>, const AffordanceMapRecord*> maps;
  for (const AffordanceMapRecord& m : in.maps) maps[{m.object_id, m.text, m.selection}] = &m;
  const CloudIndex no_cloud({});
  static const std::vector<uint8_t> kNone;
  // Partial views: the full labelled cloud of each view object, per (object, text) its labels.
  struct ViewTruth {
    const CloudIndex* index = nullptr;
    const ViewLabelsRecord* labels = nullptr;
  };
  std::map<std::string, std::unique_ptr<CloudIndex>> view_index;
  std::map<std::pair<std::string, std::string>, ViewTruth> view_truth;
  std::map<std::string, const ObjectViewRecord*> view_of;
  for (const ObjectViewRecord& v : in.views) {
    view_of[v.object_id] = &v;
    if (v.gt_points.empty()) continue;
    const CloudIndex* idx =
        (view_index[v.object_id] = std::make_unique<CloudIndex>(v.gt_points)).get();
    for (const ViewLabelsRecord& l : v.gt_labels) view_truth[{v.object_id, l.text}] = {idx, &l};
  }
  for (const TrialRecord& t : in.trials) {
    CheckedTrial ct;
    ct.trial = &t;
    auto ci = index.find(t.key.object_id);
    auto mi = maps.find({t.key.object_id, t.key.affordance, t.key.selection});
    auto vi = view_truth.find({t.key.object_id, t.key.affordance});
    if (ci != index.end() && mi != maps.end() && vi != view_truth.end()) {
      // A partial view: the predicted region on the cloud the engine saw, the ground truth on
      // the full labelled cloud (the pads may touch what the camera did not see).
      try {
        const ContactCheck pred =
            CheckContacts(t.contacts_after_close, *ci->second, mi->second->predicted, kNone, kNone);
        ct.check = CheckContacts(t.contacts_after_close, *vi->second.index, kNone,
                                 vi->second.labels->grasp_region, vi->second.labels->region);
        ct.check.share_in_pred = pred.share_in_pred;
        ct.check.both_pads_in_pred = pred.both_pads_in_pred;
        ct.check.agreement.reset();  // the two regions are over different clouds
      } catch (const InputError& e) {
        throw InputError(in.store_path, "object_views." + t.key.object_id, e.what());
      }
    } else if (ci != index.end() && mi != maps.end()) {
      try {
        ct.check = CheckContacts(t.contacts_after_close, *ci->second, mi->second->predicted,
                                 mi->second->gt_grasp_region, mi->second->gt_region);
      } catch (const InputError& e) {
        throw InputError(in.store_path,
                         "affordance_maps." + t.key.object_id + "." + t.key.affordance, e.what());
      }
    } else {
      ct.check = CheckContacts(t.contacts_after_close, no_cloud, kNone, kNone, kNone);
    }
    r.checked.push_back(ct);
  }
  r.selections = in.run.info.selections.empty() ? std::vector<std::string>{kSelectionRaw}
                                                : in.run.info.selections;
  const std::string& primary = r.selections.front();
  auto trials_of = [&r](const std::string& selection) {
    std::vector<CheckedTrial> out;
    for (const CheckedTrial& ct : r.checked) {
      if (ct.trial->key.selection == selection) out.push_back(ct);
    }
    return out;
  };
  // The main tables: every trial of a single-selection run (exactly as before selections
  // existed), the first selection's of a run with several.
  const std::vector<CheckedTrial> main = r.multi_selection() ? trials_of(primary) : r.checked;
  r.overall = Aggregate("all", main);
  r.by_affordance = AggregateBy(GroupBy::kAffordance, main);
  r.by_category = AggregateBy(GroupBy::kCategory, main);
  r.by_object = AggregateBy(GroupBy::kObject, main);
  r.function_enabled = Aggregate("all", r.checked).function_trials > 0;

  std::vector<MaskPair> masks;
  for (const AffordanceMapRecord& m : in.maps) {
    if (m.selection != primary && r.multi_selection()) continue;  // the same map per selection
    if (!m.gt_region.empty() && m.gt_region.size() == m.predicted.size()) {
      masks.push_back({m.text, m.predicted, m.gt_region});
    }
  }
  r.affordance = ComputeAffordanceMetrics(masks);
  for (const std::string& selection : r.selections) {
    SelectionReport sr;
    sr.selection = selection;
    const std::vector<CheckedTrial> trials = trials_of(selection);
    sr.overall = Aggregate(selection, trials);
    sr.by_affordance = AggregateBy(GroupBy::kAffordance, trials);
    sr.by_category = AggregateBy(GroupBy::kCategory, trials);
    std::vector<PosePair> poses;
    double score_sum = 0;
    int64_t scored = 0;
    for (const AffordanceMapRecord& m : in.maps) {
      if (m.selection != selection && r.multi_selection()) continue;
      poses.push_back({m.object_id, m.text, m.gt_poses, m.predicted_poses});
      sr.candidates += m.candidates;
      sr.collision_dropped += m.collision_dropped;
      for (uint8_t c : m.pose_collides) sr.returned_colliding += c != 0;
      for (float v : m.pose_scores) score_sum += v;
      scored += static_cast<int64_t>(m.pose_scores.size());
    }
    sr.poses = ComputePoseMetrics(poses);
    if (scored > 0) sr.mean_pose_score = score_sum / scored;
    std::vector<double> ms;
    for (const DetectionTimeRecord& d : in.detection_times) {
      if (d.selection == selection) ms.push_back(d.detect_ms);
    }
    sr.objects_detected = static_cast<int64_t>(ms.size());
    if (!ms.empty()) sr.detect_ms_median = Median(ms);
    r.by_selection.push_back(std::move(sr));
  }
  r.poses = r.by_selection.front().poses;
  std::map<std::string, bool> same_regions;  // function text -> every map has region == grasp
  for (const AffordanceMapRecord& m : in.maps) {
    if (m.kind != AffordanceKind::kFunction || m.gt_region.empty()) continue;
    auto [it, fresh] = same_regions.emplace(m.text, true);
    it->second = it->second && m.gt_grasp_region == m.gt_region;
  }
  for (const auto& [text, same] : same_regions) {
    if (same) r.grasp_region_is_region.insert(text);
  }
  if (!in.views.empty()) {
    auto view_name = [&](const std::string& object_id) {
      auto it = view_of.find(object_id);
      return it == view_of.end() ? std::string("full") : it->second->view;
    };
    // The run's primary (first) selection, as the main tables: its trials and its maps.
    std::map<std::string, std::vector<CheckedTrial>> trials_of_view;
    std::map<std::string, std::vector<MaskPair>> masks_of;
    std::map<std::string, std::set<std::string>> objects_of;
    std::map<std::string, std::vector<double>> seen_of, render_of;
    for (const CheckedTrial& ct : main) {
      trials_of_view[view_name(ct.trial->key.object_id)].push_back(ct);
    }
    for (const AffordanceMapRecord& m : in.maps) {
      if (m.selection != primary && r.multi_selection()) continue;  // the same map per selection
      const std::string v = view_name(m.object_id);
      objects_of[v].insert(m.object_id);
      if (!m.gt_region.empty() && m.gt_region.size() == m.predicted.size()) {
        masks_of[v].push_back({m.text, m.predicted, m.gt_region});
      }
    }
    for (const ObjectViewRecord& v : in.views) {
      seen_of[v.view].push_back(static_cast<double>(v.seen_points));
      render_of[v.view].push_back(v.render_ms);
    }
    std::vector<std::string> names;
    if (trials_of_view.count("full") || objects_of.count("full")) names.push_back("full");
    std::set<std::string> partial;
    for (const auto& [name, trials] : trials_of_view) {
      if (name != "full") partial.insert(name);
    }
    for (const auto& [name, objects] : objects_of) {
      if (name != "full") partial.insert(name);
    }
    names.insert(names.end(), partial.begin(), partial.end());
    const bool pooled = partial.size() > 1;
    if (pooled) names.push_back("partial (pooled)");
    for (const std::string& name : names) {
      ViewStats vs;
      vs.view = name;
      std::vector<CheckedTrial> trials;
      std::vector<MaskPair> masks;
      std::vector<double> seen, render;
      const std::set<std::string> members =
          name == "partial (pooled)" ? partial : std::set<std::string>{name};
      for (const std::string& m : members) {
        trials.insert(trials.end(), trials_of_view[m].begin(), trials_of_view[m].end());
        masks.insert(masks.end(), masks_of[m].begin(), masks_of[m].end());
        seen.insert(seen.end(), seen_of[m].begin(), seen_of[m].end());
        render.insert(render.end(), render_of[m].begin(), render_of[m].end());
        vs.objects += static_cast<int64_t>(objects_of[m].size());
      }
      vs.stats = Aggregate(name, trials);
      vs.by_category = AggregateBy(GroupBy::kCategory, trials);
      vs.affordance = ComputeAffordanceMetrics(masks);
      if (!seen.empty()) vs.seen_points_median = Median(seen);
      if (!render.empty()) vs.render_ms_median = Median(render);
      r.by_view.push_back(std::move(vs));
    }
    if (!r.by_view.empty() && r.by_view.front().view == "full") {
      const GroupStats& full = r.by_view.front().stats;
      for (ViewStats& vs : r.by_view) {
        if (vs.view == "full" || !full.success.rate || !vs.stats.success.rate) continue;
        vs.success_drop = *full.success.rate - *vs.stats.success.rate;
        if (full.consistent_success.rate && vs.stats.consistent_success.rate) {
          vs.consistent_drop = *full.consistent_success.rate - *vs.stats.consistent_success.rate;
        }
      }
    }
  }
  return r;
}

namespace {

// What consistent success means for function words without a separate grasp region.
std::string GraspRegionNote(const Report& r) {
  std::string texts;
  for (const std::string& t : r.grasp_region_is_region) texts += (texts.empty() ? "" : ", ") + t;
  return "Function words without a separate grasp region in their labels (" + texts +
         "; grasp region = region, as in a 3DAP import): for them affordance-consistent success "
         "means both pads on the word's own region (e.g. a knife's blade for cut), not on the "
         "part one holds to use it.";
}

// What functional success means (function-v1 runs only).
std::string FunctionNote() {
  return "Functional success (function-v1) = the grasp held and lets the object do what the "
         "text asks: for grasp-type words it is affordance-consistent success; for pour, "
         "contain, cut, stab and pound the functional test run after the shake passed "
         "(physics README). Its denominator is every trial of the affordance, so it never "
         "exceeds success; words without a test show \"no test\". Failures: fail_dropped (the "
         "test shook the object loose), fail_obstructed (the gripper covers the word's region), "
         "fail_off_region (grasp-type: held off the grasp region), not_tested (the grasp failed "
         "first, or no ground-truth region).";
}

// --- pose selections side by side (runs with more than one selection) ---

// The rows of the side-by-side tables: "all", then each affordance (or category), and per
// selection its stats of that group (nullptr: the selection has no trials of it).
struct SelectionRow {
  std::string name;
  std::vector<const GroupStats*> per_selection;
};
std::vector<SelectionRow> SelectionRows(const Report& r, bool categories) {
  std::vector<SelectionRow> rows;
  std::map<std::string, size_t> index;
  rows.push_back({"all", {}});
  for (const SelectionReport& sr : r.by_selection) rows[0].per_selection.push_back(&sr.overall);
  for (size_t s = 0; s < r.by_selection.size(); ++s) {
    const auto& groups =
        categories ? r.by_selection[s].by_category : r.by_selection[s].by_affordance;
    for (const GroupStats& g : groups) {
      auto [it, fresh] = index.emplace(g.name, rows.size());
      if (fresh) rows.push_back({g.name, std::vector<const GroupStats*>(r.by_selection.size())});
      rows[it->second].per_selection[s] = &g;
    }
  }
  return rows;
}

std::string SelectionNote(const Report& r) {
  return "This run trialled " + std::to_string(r.selections.size()) +
         " pose selections on the same objects, queries and detection seed (" +
         JoinSelections(r.selections) +
         "): raw = the sampler's first draws (the paper's method); evaluator = oversampled "
         "draws without cloud collisions, best-scored by the grasp evaluator. The other tables "
         "of this report are the first selection's (" +
         r.selections.front() + ").";
}

json SelectionsJson(const Report& r) {
  json out = json::array();
  for (const SelectionReport& sr : r.by_selection) {
    json s = {{"selection", sr.selection},
              {"overall", GroupJson(sr.overall, "name", r.function_enabled)},
              {"affordances", json::array()},
              {"categories", json::array()},
              {"detect_ms_median_per_object",
               sr.detect_ms_median ? json(*sr.detect_ms_median) : json(nullptr)},
              {"objects_detected", sr.objects_detected},
              {"candidates", sr.candidates},
              {"collision_dropped", sr.collision_dropped},
              {"returned_colliding", sr.returned_colliding},
              {"mean_pose_score", Opt(sr.mean_pose_score)},
              {"pose_metrics",
               {{"mcr", Opt(sr.poses.mcr)},
                {"mesm", Opt(sr.poses.mesm)},
                {"pairs_with_truth", sr.poses.pairs_with_truth}}}};
    for (const GroupStats& g : sr.by_affordance)
      s["affordances"].push_back(GroupJson(g, "text", r.function_enabled));
    for (const GroupStats& g : sr.by_category)
      s["categories"].push_back(GroupJson(g, "category", r.function_enabled));
    out.push_back(std::move(s));
  }
  return out;
}

std::string SelectionsMarkdown(const Report& r) {
  std::ostringstream s;
  const bool f = r.function_enabled;
  s << "## Pose selections side by side\n\n" << SelectionNote(r) << "\n\n";
  auto table = [&](bool categories) {
    s << "| " << (categories ? "category" : "affordance") << " |";
    for (const std::string& sel : r.selections) {
      s << " " << sel << " trials | " << sel << " success | 95% | " << sel << " consistent | 95% |";
      if (f) s << " " << sel << " functional | 95% |";
    }
    s << "\n|---|";
    for (size_t i = 0; i < r.selections.size(); ++i)
      s << (f ? "---:|---:|---:|---:|---:|---:|---:|" : "---:|---:|---:|---:|---:|");
    s << "\n";
    for (const SelectionRow& row : SelectionRows(r, categories)) {
      s << "| " << MdEscape(row.name) << " |";
      for (const GroupStats* g : row.per_selection) {
        if (!g) {
          s << (f ? " 0 | - | | - | | - | |" : " 0 | - | | - | |");
          continue;
        }
        s << " " << g->trials << " | " << Percent(g->success.rate) << " | " << Interval(g->success)
          << " | " << Percent(g->consistent_success.rate) << " | "
          << Interval(g->consistent_success) << " |";
        if (f) {
          s << " "
            << (g->functional_success.n > 0 ? Percent(g->functional_success.rate) : "no test")
            << " | " << (g->functional_success.n > 0 ? Interval(g->functional_success) : "")
            << " |";
        }
      }
      s << "\n";
    }
    s << "\n";
  };
  table(false);
  table(true);
  s << "| selection | objects detected | median detect ms per object | candidates | dropped "
       "(cloud collision) | returned colliding | mean score | mCR | mESM |\n"
       "|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const SelectionReport& sr : r.by_selection) {
    s << "| " << sr.selection << " | " << sr.objects_detected << " | "
      << (sr.detect_ms_median ? Fixed(*sr.detect_ms_median, 1) : "n/a") << " | " << sr.candidates
      << " | " << sr.collision_dropped << " | " << sr.returned_colliding << " | "
      << Number(sr.mean_pose_score) << " | " << Percent(sr.poses.mcr) << " | "
      << Number(sr.poses.mesm) << " |\n";
  }
  s << "\n";
  return s.str();
}

std::string SelectionsHtml(const Report& r) {
  std::ostringstream h;
  const bool f = r.function_enabled;
  h << "<section id='selections'><h2>Pose selections side by side</h2><p class='note'>"
    << HtmlEscape(SelectionNote(r)) << "</p>";
  auto table = [&](bool categories) {
    h << "<div class='scroll'><table><thead><tr><th rowspan='2'>"
      << (categories ? "category" : "affordance") << "</th>";
    for (const std::string& sel : r.selections) {
      h << "<th colspan='" << (f ? 4 : 3) << "'>" << HtmlEscape(sel) << "</th>";
    }
    h << "</tr><tr>";
    for (size_t i = 0; i < r.selections.size(); ++i) {
      h << "<th>trials</th><th>success <span class='ci'>[95%]</span></th><th>consistent "
           "<span class='ci'>[95%]</span></th>";
      if (f) h << "<th>functional <span class='ci'>[95%]</span></th>";
    }
    h << "</tr></thead><tbody>";
    for (const SelectionRow& row : SelectionRows(r, categories)) {
      h << "<tr><td class='name'>" << HtmlEscape(row.name) << "</td>";
      for (const GroupStats* g : row.per_selection) {
        if (!g) {
          h << "<td>0</td><td>-</td><td>-</td>" << (f ? "<td>-</td>" : "");
          continue;
        }
        h << "<td>" << g->trials << "</td><td>" << Percent(g->success.rate) << " <span class='ci'>"
          << Interval(g->success) << "</span></td><td>" << Percent(g->consistent_success.rate)
          << " <span class='ci'>" << Interval(g->consistent_success) << "</span></td>";
        if (f) {
          h << "<td>"
            << (g->functional_success.n > 0
                    ? Percent(g->functional_success.rate) + " <span class='ci'>" +
                          Interval(g->functional_success) + "</span>"
                    : std::string("<span class='ci'>no test</span>"))
            << "</td>";
        }
      }
      h << "</tr>";
    }
    h << "</tbody></table></div>";
  };
  table(false);
  table(true);
  h << "<div class='scroll'><table><thead><tr><th>selection</th><th>objects "
       "detected</th><th>median "
       "detect ms per object</th><th>candidates</th><th>dropped (cloud collision)</th><th>returned "
       "colliding</th><th>mean score</th><th>mCR</th><th>mESM</th></tr></thead><tbody>";
  for (const SelectionReport& sr : r.by_selection) {
    h << "<tr><td class='name'>" << HtmlEscape(sr.selection) << "</td><td>" << sr.objects_detected
      << "</td><td>" << (sr.detect_ms_median ? Fixed(*sr.detect_ms_median, 1) : "n/a")
      << "</td><td>" << sr.candidates << "</td><td>" << sr.collision_dropped << "</td><td>"
      << sr.returned_colliding << "</td><td>" << Number(sr.mean_pose_score) << "</td><td>"
      << Percent(sr.poses.mcr) << "</td><td>" << Number(sr.poses.mesm) << "</td></tr>";
  }
  h << "</tbody></table></div></section>";
  return h.str();
}

}  // namespace

std::string ReportJson(const Report& r) {
  const RunInfo& run = r.inputs.run.info;
  json j;
  j["format"] = "affordbench-report";
  j["version"] = kReportFormatVersion;
  j["store"] = r.inputs.store_path;
  j["run"] = {{"name", run.name},
              {"scenario", run.scenario},
              {"scenario_hash", run.scenario_hash},
              {"checkpoint_hash", run.checkpoint_hash},
              {"protocol", run.protocol},
              {"seed", run.seed},
              {"bullet_version", run.bullet_version},
              {"binary_version", run.binary_version},
              {"schema_version", r.inputs.run.schema_version},
              {"created_utc", run.created_utc}};
  j["function_v1"] = r.function_enabled;
  j["overall"] = GroupJson(r.overall, "name", r.function_enabled);
  j["affordances"] = json::array();
  for (const GroupStats& g : r.by_affordance) {
    json a = GroupJson(g, "text", r.function_enabled);
    a["grasp_region_is_region"] = r.grasp_region_is_region.count(g.name) > 0;
    j["affordances"].push_back(std::move(a));
  }
  j["categories"] = json::array();
  for (const GroupStats& g : r.by_category)
    j["categories"].push_back(GroupJson(g, "category", r.function_enabled));
  j["objects"] = json::array();
  for (const GroupStats& g : r.by_object)
    j["objects"].push_back(GroupJson(g, "object", r.function_enabled));
  j["object_checks"] = json::array();
  j["warnings"] = json::array();
  for (const ObjectCheckRecord& c : r.inputs.object_checks) {
    j["object_checks"].push_back(ObjectCheckJson(c));
    for (const ObjectNoteRecord& n : c.notes) {
      if (n.level == "warning") {
        j["warnings"].push_back(
            {{"object", c.object_id}, {"code", n.code}, {"message", n.message}});
      }
    }
  }
  j["objects_with_warnings"] = ObjectsWithWarnings(r.inputs.object_checks);
  if (!r.by_view.empty()) {
    j["views"] = json::array();
    for (const ViewStats& v : r.by_view) {
      json jv = GroupJson(v.stats, "view", r.function_enabled);
      jv["objects"] = v.objects;
      jv["miou_texts"] = Opt(v.affordance.miou_texts);
      jv["map_pairs"] = v.affordance.pairs;
      jv["seen_points_median"] = Opt(v.seen_points_median);
      jv["render_ms_median"] = Opt(v.render_ms_median);
      jv["success_drop_vs_full"] = Opt(v.success_drop);
      jv["consistent_drop_vs_full"] = Opt(v.consistent_drop);
      jv["categories"] = json::array();
      for (const GroupStats& g : v.by_category) {
        jv["categories"].push_back(GroupJson(g, "category", r.function_enabled));
      }
      j["views"].push_back(std::move(jv));
    }
    j["object_views"] = json::array();
    for (const ObjectViewRecord& v : r.inputs.views) {
      j["object_views"].push_back({{"object", v.object_id},
                                   {"base_object", v.base_object_id},
                                   {"view", v.view},
                                   {"camera", json::parse(v.view_json, nullptr, false)},
                                   {"seen_points", v.seen_points},
                                   {"distinct_points", v.distinct_points},
                                   {"render_ms", v.render_ms}});
    }
  }
  if (r.multi_selection()) {  // a single-selection run's report.json is what it was
    j["primary_selection"] = r.selections.front();
    j["selections"] = SelectionsJson(r);
  }

  json a = {{"pairs", r.affordance.pairs},
            {"acc", Opt(r.affordance.acc)},
            {"macc", Opt(r.affordance.macc)},
            {"miou_texts", Opt(r.affordance.miou_texts)},
            {"miou_pairs", Opt(r.affordance.miou_pairs)},
            {"miou_definition",
             "miou_texts: mean of per-text IoU (the paper's mIoU); miou_pairs: weighted by "
             "(object, text) pairs (the official code's intent)"},
            {"iou_undefined", r.affordance.iou_undefined},
            {"per_text", json::array()}};
  for (const auto& [text, t] : r.affordance.per_text) {
    a["per_text"].push_back({{"text", text},
                             {"pairs", t.pairs},
                             {"accuracy", Opt(t.accuracy)},
                             {"iou", Opt(t.iou)},
                             {"tp", t.counts.tp},
                             {"fp", t.counts.fp},
                             {"tn", t.counts.tn},
                             {"fn", t.counts.fn}});
  }
  j["affordance_metrics"] = a;
  const PoseMetrics& p = r.poses;
  j["pose_metrics"] = {
      {"pairs", p.pairs},
      {"pairs_with_truth", p.pairs_with_truth},
      {"paper_compatible",
       {{"definition", "3DAPNet utils/eval.py @1ec2917, with qw>=0 canonicalisation"},
        {"mcr", Opt(p.mcr)},
        {"mcr_threshold", kCoverageThreshold7d},
        {"mesm", Opt(p.mesm)},
        {"mesm_pairs", p.esm_pairs},
        {"mesm_dropped_above_1", p.esm_dropped}}},
      {"affordbench",
       {{"control_point_coverage", Opt(p.cp_coverage)},
        {"control_point_radius_m", kControlPointCoverageRadius},
        {"control_point_min_distance_m", Opt(p.cp_min_distance_m)},
        {"translation_coverage", Opt(p.translation_coverage)},
        {"translation_radius_m", kTranslationCoverageRadius}}}};
  return j.dump(2) + "\n";
}

std::string TrialsCsv(const Report& r) {
  std::ostringstream s;
  s << "run,object_id,category,affordance,kind,pose_index,qx,qy,qz,qw,tx,ty,tz,outcome,"
       "contacts_after_close,contacts_matched,share_in_pred,share_in_gt,both_pads_in_pred,"
       "both_pads_in_gt,consistent_success,object_translation_m,object_rotation_rad,sim_time_s,"
       "wall_time_s,steps"
    << (r.function_enabled ? ",function_test,functional_outcome,function_clearance_m,"
                             "functional_verdict,functional_success"
                           : "")
    << (r.multi_selection() ? ",selection" : "") << "\n";
  for (const CheckedTrial& ct : r.checked) {
    const TrialRecord& t = *ct.trial;
    s << CsvField(r.inputs.run.info.name) << ',' << CsvField(t.key.object_id) << ','
      << CsvField(t.category) << ',' << CsvField(t.key.affordance) << ','
      << AffordanceKindName(t.kind) << ',' << t.key.pose_index;
    for (double v : t.X_OG) s << ',' << Fixed(v, 6);
    s << ',' << t.outcome << ',' << ct.check.contacts << ',' << ct.check.matched << ','
      << CsvOpt(ct.check.share_in_pred) << ',' << CsvOpt(ct.check.share_in_gt) << ','
      << int(ct.check.both_pads_in_pred) << ',' << int(ct.check.both_pads_in_gt) << ','
      << int(t.success() && ct.check.both_pads_in_gt) << ',' << Fixed(t.object_translation_m, 6)
      << ',' << Fixed(t.object_rotation_rad, 6) << ',' << Fixed(t.sim_time_s, 4) << ','
      << Fixed(t.wall_time_s, 4) << ',' << t.steps;
    if (r.function_enabled) {
      const std::optional<std::string> verdict = FunctionalVerdict(ct);
      s << ',' << CsvField(t.function_test) << ',' << t.functional_outcome << ','
        << (std::isnan(t.function_clearance_m) ? "" : Fixed(t.function_clearance_m, 6)) << ','
        << verdict.value_or("") << ','
        << (verdict ? std::to_string(int(*verdict == kFunctionalPass)) : "");
    }
    if (r.multi_selection()) s << ',' << CsvField(t.key.selection);
    s << '\n';
  }
  return s.str();
}

std::string SummaryMarkdown(const Report& r) {
  const RunInfo& run = r.inputs.run.info;
  std::ostringstream s;
  s << "# AffordBench report: " << run.name << "\n\n";
  s << "- scenario: `" << run.scenario << "` (hash " << run.scenario_hash << ")\n";
  s << "- checkpoint: " << run.checkpoint_hash << "; protocol: `" << run.protocol << "`; seed "
    << run.seed << "\n";
  s << "- Bullet " << run.bullet_version << ", affordbench " << run.binary_version << ", created "
    << run.created_utc << "\n\n";
  const GroupStats& o = r.overall;
  s << "**" << o.trials << " trials**: success " << Percent(o.success.rate) << " "
    << Interval(o.success) << ", affordance-consistent success "
    << Percent(o.consistent_success.rate) << " " << Interval(o.consistent_success);
  if (r.function_enabled) {
    s << ", functional success " << Percent(o.functional_success.rate) << " "
      << Interval(o.functional_success) << " (function-v1, over the " << o.functional_success.n
      << " trials with a functional test)";
  }
  s << " (Wilson 95%).\n\n";
  auto table = [&](const std::vector<GroupStats>& groups, const char* col) {
    const bool f = r.function_enabled;
    s << "| " << col << " | trials | success | 95% | consistent | 95% | "
      << (f ? "functional | 95% | " : "") << "in pred | in GT |\n";
    s << "|---|---:|---:|---:|---:|---:|" << (f ? "---:|---:|" : "") << "---:|---:|\n";
    for (const GroupStats& g : groups) {
      s << "| " << MdEscape(g.name) << " | " << g.trials << " | " << Percent(g.success.rate)
        << " | " << Interval(g.success) << " | " << Percent(g.consistent_success.rate) << " | "
        << Interval(g.consistent_success) << " | ";
      if (f) {
        s << (g.functional_success.n > 0 ? Percent(g.functional_success.rate) : "no test") << " | "
          << (g.functional_success.n > 0 ? Interval(g.functional_success) : "") << " | ";
      }
      s << Percent(g.contact_in_pred) << " | " << Percent(g.contact_in_gt) << " |\n";
    }
    s << "\n";
  };
  s << "## Per affordance\n\n";
  table(r.by_affordance, "affordance");
  if (!r.grasp_region_is_region.empty()) {
    s << GraspRegionNote(r) << "\n\n";
  }
  if (r.function_enabled) {
    s << FunctionNote() << "\n\n## Functional outcomes (function-v1)\n\n| affordance |";
    for (const std::string& v : KnownFunctionalVerdicts()) s << " " << v << " |";
    s << "\n|---|";
    for (size_t i = 0; i < KnownFunctionalVerdicts().size(); ++i) s << "---:|";
    s << "\n";
    for (const GroupStats& g : r.by_affordance) {
      s << "| " << MdEscape(g.name) << " |";
      if (g.functional_success.n == 0) {
        for (size_t i = 0; i < KnownFunctionalVerdicts().size(); ++i) s << " - |";
      } else {
        for (const std::string& v : KnownFunctionalVerdicts()) {
          const auto it = g.functional_outcomes.find(v);
          s << " " << (it == g.functional_outcomes.end() ? 0 : it->second) << " |";
        }
      }
      s << "\n";
    }
    s << "\n";
  }
  s << "## Per category\n\n";
  table(r.by_category, "category");
  if (!r.by_view.empty()) {
    s << "## Per view\n\nWhat the engine was shown: the full cloud, or a virtual D435's partial "
         "view (consistent success judged on the full labelled cloud; map IoU on the view's "
         "cloud, labelled from the nearest full-cloud point). Drop = full minus the view, in "
         "points.\n\n";
    s << "| view | objects | trials | success | 95% | consistent | 95% | map mIoU | drop "
         "(success) | drop (consistent) | seen points (median) | render ms (median) |\n";
    s << "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    auto points = [](const std::optional<double>& d) {
      return d ? Fixed(100 * *d, 1) : std::string("-");
    };
    for (const ViewStats& v : r.by_view) {
      const GroupStats& g = v.stats;
      s << "| " << MdEscape(v.view) << " | " << v.objects << " | " << g.trials << " | "
        << Percent(g.success.rate) << " | " << Interval(g.success) << " | "
        << Percent(g.consistent_success.rate) << " | " << Interval(g.consistent_success) << " | "
        << Percent(v.affordance.miou_texts) << " | " << points(v.success_drop) << " | "
        << points(v.consistent_drop) << " | "
        << (v.seen_points_median ? Fixed(*v.seen_points_median, 0) : "-") << " | "
        << (v.render_ms_median ? Fixed(*v.render_ms_median, 0) : "-") << " |\n";
    }
    s << "\n### Per view and category\n\n| view | category | trials | success | 95% | "
         "consistent | 95% |\n|---|---|---:|---:|---:|---:|---:|\n";
    for (const ViewStats& v : r.by_view) {
      for (const GroupStats& g : v.by_category) {
        s << "| " << MdEscape(v.view) << " | " << MdEscape(g.name) << " | " << g.trials << " | "
          << Percent(g.success.rate) << " | " << Interval(g.success) << " | "
          << Percent(g.consistent_success.rate) << " | " << Interval(g.consistent_success)
          << " |\n";
      }
    }
    s << "\n";
  }
  if (r.multi_selection()) s << SelectionsMarkdown(r);
  const std::vector<ObjectCheckRecord>& checks = r.inputs.object_checks;
  if (!checks.empty()) {
    s << "## Objects\n\nHull fit: share of surface samples more than "
      << Fixed(1000 * checks.front().tolerance_m, 1)
      << " mm outside every collision hull / inside one, and of the collision surface more "
         "than that off the object (goal <= 1 % each).\n\n";
    s << "| object | hulls | outside | buried | overhang | fit | mass | warnings |\n";
    s << "|---|---:|---:|---:|---:|---|---:|---:|\n";
    for (const ObjectCheckRecord& c : checks) {
      s << "| " << MdEscape(c.object_id) << " | " << c.hulls << " | " << Share(c.outside_share)
        << " | " << Share(c.buried_share) << " | " << Share(c.overhang_share) << " | "
        << (c.meets_goal ? "ok" : "**below goal**") << " | " << Fixed(1000 * c.mass_kg, 1)
        << " g | " << c.warnings() << " |\n";
    }
    s << "\n## Warnings\n\n";
    if (ObjectsWithWarnings(checks) == 0) s << "None.\n";
    for (const ObjectCheckRecord& c : checks) {
      for (const ObjectNoteRecord& n : c.notes) {
        if (n.level == "warning") s << "- " << MdEscape(n.message) << "\n";
      }
    }
    s << "\n";
  }
  s << "## Outcomes\n\n| outcome | count |\n|---|---:|\n";
  for (const auto& [outcome, count] : o.outcomes) s << "| " << outcome << " | " << count << " |\n";
  s << "\n## Affordance maps (binary per queried text)\n\n";
  s << "Acc " << Percent(r.affordance.acc) << ", mAcc " << Percent(r.affordance.macc) << ", mIoU "
    << Percent(r.affordance.miou_texts) << " (mean over texts, the paper's; "
    << Percent(r.affordance.miou_pairs) << " weighted by pairs) over " << r.affordance.pairs
    << " pairs.\n\n";
  s << "## Poses\n\n";
  s << "- paper-compatible (3DAPNet): mCR@0.2 " << Percent(r.poses.mcr) << ", mESM "
    << Number(r.poses.mesm) << " (" << r.poses.esm_pairs << " pairs, " << r.poses.esm_dropped
    << " dropped with ESM > 1.0)\n";
  s << "- AffordBench: 2F-85 control-point coverage@2cm " << Percent(r.poses.cp_coverage)
    << ", mean min control-point distance "
    << (r.poses.cp_min_distance_m ? Fixed(1000 * *r.poses.cp_min_distance_m, 1) + " mm" : "n/a")
    << ", translation coverage@2cm (6-DOF GraspNet) " << Percent(r.poses.translation_coverage)
    << "\n";
  return s.str();
}

std::string ReportHtml(const Report& r, const std::vector<Picture>& pictures) {
  const RunInfo& run = r.inputs.run.info;
  const GroupStats& o = r.overall;
  std::ostringstream h;
  h << "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>AffordBench report: "
    << HtmlEscape(run.name) << "</title><style>" << kCss << "</style></head><body>";
  h << "<header><h1>AffordBench report: " << HtmlEscape(run.name) << "</h1><div class='meta'>"
    << "scenario " << HtmlEscape(run.scenario) << " · checkpoint "
    << HtmlEscape(run.checkpoint_hash) << " · protocol " << HtmlEscape(run.protocol) << " · seed "
    << run.seed << " · Bullet " << HtmlEscape(run.bullet_version) << " · affordbench "
    << HtmlEscape(run.binary_version) << " · " << HtmlEscape(run.created_utc)
    << "</div></header><main>";

  h << "<section><h2>Summary</h2><div class='cards'>";
  auto card = [&](const std::string& value, const std::string& label) {
    h << "<div class='card'><div class='v'>" << value << "</div><div class='l'>" << label
      << "</div></div>";
  };
  card(std::to_string(o.trials), "trials");
  card(Percent(o.success.rate), "success " + Interval(o.success));
  card(Percent(o.consistent_success.rate),
       "affordance-consistent success " + Interval(o.consistent_success));
  if (r.function_enabled) {
    card(Percent(o.functional_success.rate),
         "functional success (function-v1) " + Interval(o.functional_success));
  }
  card(Percent(o.contact_in_gt), "contact impulse in GT grasp region");
  card(Percent(r.affordance.miou_texts), "mIoU of predicted maps (mean over texts)");
  h << "</div><p class='note'>Intervals are Wilson 95% score intervals (in %). "
       "Affordance-consistent success = success and both pads in the ground-truth grasp region "
       "(contacts after the close, each matched to the nearest cloud point within 5 "
       "mm).</p></section>";

  h << "<section id='affordances'><h2>Per affordance</h2>"
    << RateChartSvg(r.by_affordance, r.function_enabled)
    << GroupTableHtml(r.by_affordance, "affordance", true, r.function_enabled)
    << "<p class='note'>kind: <i>grasp</i> words are a grasp (the text's region is where to "
       "hold); <i>function</i> words name what a part does, so contacts are expected in the GT "
       "grasp region and <i>not</i> in the predicted function region.</p>";
  if (!r.grasp_region_is_region.empty()) {
    h << "<p class='note'>" << HtmlEscape(GraspRegionNote(r)) << "</p>";
  }
  if (r.function_enabled) h << "<p class='note'>" << HtmlEscape(FunctionNote()) << "</p>";
  h << "</section>";
  h << "<section id='categories'><h2>Per category</h2>"
    << RateChartSvg(r.by_category, r.function_enabled)
    << GroupTableHtml(r.by_category, "category", false, r.function_enabled) << "</section>";
  if (!r.by_view.empty()) {
    std::vector<GroupStats> views;
    for (const ViewStats& v : r.by_view) views.push_back(v.stats);
    h << "<section id='views'><h2>Per view</h2>" << RateChartSvg(views, r.function_enabled)
      << GroupTableHtml(views, "view", false, r.function_enabled)
      << "<div class='scroll'><table><thead><tr><th>view</th><th>objects</th><th>map "
         "mIoU</th><th>drop in success</th><th>drop in consistent success</th><th>seen points "
         "(median)</th><th>render ms (median)</th></tr></thead><tbody>";
    auto points = [](const std::optional<double>& d) {
      return d ? Fixed(100 * *d, 1) + " pts" : std::string("-");
    };
    for (const ViewStats& v : r.by_view) {
      h << "<tr><td class='name'>" << HtmlEscape(v.view) << "</td><td>" << v.objects << "</td><td>"
        << Percent(v.affordance.miou_texts) << "</td><td>" << points(v.success_drop) << "</td><td>"
        << points(v.consistent_drop) << "</td><td>"
        << (v.seen_points_median ? Fixed(*v.seen_points_median, 0) : "-") << "</td><td>"
        << (v.render_ms_median ? Fixed(*v.render_ms_median, 0) : "-") << "</td></tr>";
    }
    h << "</tbody></table></div>";
    for (const ViewStats& v : r.by_view) {
      h << "<h3>" << HtmlEscape(v.view) << ", per category</h3>"
        << GroupTableHtml(v.by_category, "category", false, r.function_enabled);
    }
    h << "<p class='note'>What the engine was shown: the full cloud, or a virtual RealSense "
         "D435's partial view (sim/src/render/README.md, \"Depth camera\"). Consistent success "
         "is judged on the full labelled cloud; map IoU on the view's own cloud, labelled from "
         "the nearest full-cloud point. Drop = the full view's rate minus the view's.</p>"
         "</section>";
  }
  if (r.multi_selection()) h << SelectionsHtml(r);

  const std::vector<ObjectCheckRecord>& checks = r.inputs.object_checks;
  if (!checks.empty()) {
    const int warned = ObjectsWithWarnings(checks);
    h << "<section id='warnings'><h2>Warnings</h2>";
    if (warned == 0) h << "<p class='note'>No object had a plausibility warning.</p>";
    h << "<ul class='warnings'>";
    for (const ObjectCheckRecord& c : checks) {
      for (const ObjectNoteRecord& n : c.notes) {
        if (n.level == "warning") h << "<li>" << HtmlEscape(n.message) << "</li>";
      }
    }
    h << "</ul>";
    bool any_info = false;
    for (const ObjectCheckRecord& c : checks) {
      for (const ObjectNoteRecord& n : c.notes) any_info = any_info || n.level == "info";
    }
    if (any_info) {
      h << "<details><summary>Information</summary><ul class='warnings'>";
      for (const ObjectCheckRecord& c : checks) {
        for (const ObjectNoteRecord& n : c.notes) {
          if (n.level == "info") h << "<li>" << HtmlEscape(n.message) << "</li>";
        }
      }
      h << "</ul></details>";
    }
    h << "</section>";
    h << "<section id='objects-fit'><h2>Objects: collision geometry and mass</h2><div "
         "class='scroll'><table><thead><tr><th>object</th><th class='l'>source</th><th>hulls</th>"
         "<th title='surface samples farther than the tolerance outside every hull'>outside</th>"
         "<th title='surface samples deeper than the tolerance inside a hull'>buried</th>"
         "<th title='collision surface farther than the tolerance off the object'>overhang</th>"
         "<th class='l'>hull fit</th><th>mass</th><th class='l'>mass model</th><th>scale</th>"
         "<th>up</th><th>warnings</th></tr></thead><tbody>";
    for (const ObjectCheckRecord& c : checks) {
      h << "<tr" << (c.meets_goal ? "" : " class='warn'") << "><td class='name'>"
        << HtmlEscape(c.object_id) << "</td><td class='name'>" << HtmlEscape(c.source)
        << "</td><td>" << c.hulls << "</td><td>" << Share(c.outside_share) << "</td><td>"
        << Share(c.buried_share) << "</td><td>" << Share(c.overhang_share)
        << "</td><td class='name'>" << (c.meets_goal ? "ok" : "below the goal: outcomes unreliable")
        << "</td><td>" << Fixed(1000 * c.mass_kg, 1) << " g</td><td class='name'>"
        << HtmlEscape(c.mass_model) << "</td><td>" << c.scale << "</td><td>" << HtmlEscape(c.up)
        << "</td><td>" << c.warnings() << "</td></tr>";
    }
    h << "</tbody></table></div><p class='note'>Hull fit (tolerance "
      << Fixed(1000 * checks.front().tolerance_m, 1)
      << " mm, goal &le; 1 % each): of area-weighted surface samples, the share outside every "
         "collision hull (missed material) and deep inside one (phantom material); of samples "
         "on the collision surface, the share off the object. Rows below the goal are "
         "highlighted. "
      << warned << " of " << checks.size() << " objects had warnings.</p></section>";
  }

  std::vector<GroupStats> outcome_rows = {o};
  outcome_rows.insert(outcome_rows.end(), r.by_affordance.begin(), r.by_affordance.end());
  h << "<section id='outcomes'><h2>Outcome breakdown</h2>" << OutcomeChartSvg(outcome_rows)
    << "</section>";
  if (r.function_enabled) {
    h << "<section id='functional'><h2>Functional outcomes (function-v1)</h2>"
      << FunctionalChartSvg(outcome_rows)
      << "<p class='note'>Why functional tests failed, over each affordance's trials with a "
         "functional test: fail_dropped (the test shook the object loose), fail_obstructed (the "
         "gripper covers the word's region), fail_off_region (grasp-type words: held off the "
         "grasp region), not_tested (the grasp failed first, or no ground-truth "
         "region).</p></section>";
  }

  // Pictures, grouped in order of first appearance.
  std::vector<std::string> groups;
  for (const Picture& p : pictures) {
    if (std::find(groups.begin(), groups.end(), p.group) == groups.end()) groups.push_back(p.group);
  }
  for (const std::string& g : groups) {
    h << "<section id='pictures-" << (&g - groups.data()) << "'><h2>" << HtmlEscape(g) << "</h2>";
    for (const Picture& p : pictures) {
      if (p.group == g && !p.legend.empty()) {
        h << "<p class='note'>" << HtmlEscape(p.legend) << "</p>";
        break;
      }
    }
    h << "<div class='pics'>";
    for (const Picture& p : pictures) {
      if (p.group != g) continue;
      h << "<figure><img alt='" << HtmlEscape(p.title) << "' src='data:image/png;base64,"
        << Base64Encode(p.png) << "'><figcaption><b>" << HtmlEscape(p.title) << "</b>"
        << HtmlEscape(p.caption) << "</figcaption></figure>";
    }
    h << "</div></section>";
  }

  const AffordanceMetrics& a = r.affordance;
  h << "<section id='maps'><h2>Affordance maps</h2><p class='note'>Binary per queried text, as "
       "OpenAD/3DAPNet. mIoU is the paper's mean of per-text IoU; the pair-weighted mIoU weights "
       "each text by its (object, text) pairs, as the official code meant to (its weights are "
       "never incremented); see metrics/README.md.</p><div class='cards'>";
  card(Percent(a.acc), "Acc (pooled point accuracy)");
  card(Percent(a.macc), "mAcc (mean per-text accuracy)");
  card(Percent(a.miou_texts), "mIoU (foreground, mean over texts)");
  card(Percent(a.miou_pairs), "mIoU (foreground, pair-weighted)");
  card(std::to_string(a.pairs), "(object, text) pairs");
  h << "</div><table><thead><tr><th>text</th><th>pairs</th><th>accuracy</th><th>IoU</th><th>TP</th>"
       "<th>FP</th><th>FN</th><th>TN</th></tr></thead><tbody>";
  for (const auto& [text, t] : a.per_text) {
    h << "<tr><td class='name'>" << HtmlEscape(text) << "</td><td>" << t.pairs << "</td><td>"
      << Percent(t.accuracy) << "</td><td>" << Percent(t.iou) << "</td><td>" << t.counts.tp
      << "</td><td>" << t.counts.fp << "</td><td>" << t.counts.fn << "</td><td>" << t.counts.tn
      << "</td></tr>";
  }
  h << "</tbody></table></section>";

  const PoseMetrics& p = r.poses;
  h << "<section "
       "id='poses'><h2>Poses</h2><table><thead><tr><th>metric</th><th class='l'>family</th>"
       "<th>value</th><th class='l'>definition</th></tr></thead><tbody>";
  auto row = [&](const std::string& m, const std::string& fam, const std::string& v,
                 const std::string& d) {
    h << "<tr><td class='name'>" << m << "</td><td class='name'>" << fam << "</td><td>" << v
      << "</td><td class='name'>" << d << "</td></tr>";
  };
  row("mCR", "paper-compatible", Percent(p.mcr),
      "share of GT poses with a prediction within 0.2 (7-D, qw&ge;0), mean over pairs");
  row("mESM", "paper-compatible", Number(p.mesm),
      "per pair the closest (GT, prediction) 7-D distance; " + std::to_string(p.esm_dropped) +
          " of " + std::to_string(p.esm_pairs + p.esm_dropped) +
          " pairs dropped with ESM &gt; 1.0");
  row("control-point coverage", "AffordBench", Percent(p.cp_coverage),
      "share of GT poses with a prediction at a mean 2F-85 control-point distance &le; 2 cm");
  row("control-point distance", "AffordBench",
      p.cp_min_distance_m ? Fixed(1000 * *p.cp_min_distance_m, 1) + " mm" : "n/a",
      "mean over GT poses of the closest prediction's control-point distance");
  row("translation coverage", "AffordBench (6-DOF GraspNet style)", Percent(p.translation_coverage),
      "share of GT poses with a predicted translation within 2 cm");
  h << "</tbody></table><p class='note'>" << p.pairs_with_truth << " of " << p.pairs
    << " (object, text) pairs have ground-truth poses.</p></section>";

  h << "<section><details><summary>Per object (" << r.by_object.size() << ")</summary>"
    << GroupTableHtml(r.by_object, "object", false, r.function_enabled) << "</details></section>";
  h << "<p class='note'>Store " << HtmlEscape(r.inputs.store_path) << ", run id " << r.inputs.run.id
    << ", schema version " << r.inputs.run.schema_version
    << ". Generated by affordbench report; self-contained (no network).</p>";
  h << "</main></body></html>\n";
  return h.str();
}

void WriteReport(const Report& report, const std::vector<Picture>& pictures,
                 const std::string& out_dir) {
  CreateDirectories(out_dir, "--out");
  // Render everything before writing anything, so an error leaves no partial report.
  const std::string j = ReportJson(report), csv = TrialsCsv(report), md = SummaryMarkdown(report),
                    html = ReportHtml(report, pictures);
  WriteFilesAtomic({{out_dir + "/report.json", j},
                    {out_dir + "/trials.csv", csv},
                    {out_dir + "/summary.md", md},
                    {out_dir + "/report.html", html}});
}

}  // namespace affordbench::metrics
