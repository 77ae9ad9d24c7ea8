#include "affordbench/metrics/report.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "affordbench/core/error.h"
#include "metrics/test_fixtures.h"

namespace affordbench::metrics {
namespace {

using testing::TempDir;
using testing::TestRun;

std::string Slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A store with two objects, two texts (one grasp-type, one function-type) and 6 trials. With
// `function`, the run had function-v1 enabled: the held cut trial failed its test obstructed.
std::string MakeStore(const TempDir& dir, bool function = false) {
  const std::string path = dir / "results.sqlite";
  ResultsStore store(path);
  const int64_t run = store.OpenRun(TestRun());
  const std::vector<Eigen::Vector3f> points = {
      {0, 0, 0}, {0.01f, 0, 0}, {0.02f, 0, 0}, {0.03f, 0, 0}};
  store.PutObjectCloud(run, {"mug_1", "mug", points});
  store.PutObjectCloud(run, {"knife_1", "knife", points});
  AffordanceMapRecord grasp{"mug_1",
                            "grasp the handle",
                            AffordanceKind::kGrasp,
                            {1, 1, 0, 0},
                            {},
                            {1, 1, 0, 0},
                            {1, 1, 0, 0},
                            {{0, 0, 0, 1, 0, 0, 0}},
                            {{0, 0, 0, 1, 0.01, 0, 0}}};
  AffordanceMapRecord cut{"knife_1",    "cut", AffordanceKind::kFunction,
                          {0, 0, 1, 1}, {},    {0, 0, 1, 0},
                          {1, 1, 0, 0}, {},    {}};
  store.PutAffordanceMap(run, grasp);
  store.PutAffordanceMap(run, cut);
  auto trial = [&](const std::string& object, const std::string& text, AffordanceKind kind,
                   const std::string& category, int i, const std::string& outcome, double x0,
                   double x1) {
    TrialRecord t;
    t.key = {run, object, text, i};
    t.kind = kind;
    t.category = category;
    t.outcome = outcome;
    ContactRecord a, b;
    a.pad = 0;
    a.p_O = Eigen::Vector3d(x0, 0, 0);
    a.impulse = 1;
    b.pad = 1;
    b.p_O = Eigen::Vector3d(x1, 0, 0);
    b.impulse = 1;
    t.contacts_after_close = {a, b};
    if (function) {
      t.function_test = text == "cut" ? "cut" : kFunctionTestGraspType;
      if (text == "cut" && outcome == kOutcomeSuccess) {
        t.functional_outcome = kFunctionalFailObstructed;
        t.function_clearance_m = 0.004;
      }
    }
    store.InsertTrial(t);
  };
  // grasp the handle: 2 successes, one with both pads on points 0/1 (GT grasp region), one slip.
  trial("mug_1", "grasp the handle", AffordanceKind::kGrasp, "mug", 0, "success", 0.0, 0.01);
  trial("mug_1", "grasp the handle", AffordanceKind::kGrasp, "mug", 1, "success", 0.0, 0.03);
  trial("mug_1", "grasp the handle", AffordanceKind::kGrasp, "mug", 2, "slipped", 0.0, 0.01);
  // cut: 1 success holding the handle (points 0/1), 1 empty, 1 collision.
  trial("knife_1", "cut", AffordanceKind::kFunction, "knife", 0, "success", 0.0, 0.01);
  trial("knife_1", "cut", AffordanceKind::kFunction, "knife", 1, "empty", 0.0, 0.01);
  trial("knife_1", "cut", AffordanceKind::kFunction, "knife", 2, "collision_at_spawn", 0.02, 0.03);
  return path;
}

TEST(Report, PerAffordanceNumbersAreHandComputed) {
  TempDir dir;
  const Report r = ComputeReport(LoadReportInputs(MakeStore(dir)));
  ASSERT_EQ(r.by_affordance.size(), 2u);
  const GroupStats& cut = r.by_affordance[0];
  const GroupStats& grasp = r.by_affordance[1];
  EXPECT_EQ(grasp.name, "grasp the handle");
  EXPECT_EQ(grasp.trials, 3);
  EXPECT_DOUBLE_EQ(*grasp.success.rate, 2.0 / 3);
  EXPECT_DOUBLE_EQ(*grasp.consistent_success.rate, 1.0 / 3);
  EXPECT_DOUBLE_EQ(*grasp.contact_in_gt, (1.0 + 0.5 + 1.0) / 3);
  EXPECT_EQ(cut.kind, "function");
  EXPECT_DOUBLE_EQ(*cut.consistent_success.rate, 1.0 / 3);
  EXPECT_DOUBLE_EQ(*cut.contact_in_pred, (0 + 0 + 1.0) / 3);  // the blade is not held
  EXPECT_EQ(r.overall.outcomes.at("collision_at_spawn"), 1);
  EXPECT_EQ(r.by_category.size(), 2u);
  EXPECT_EQ(r.affordance.pairs, 2);
  EXPECT_DOUBLE_EQ(*r.affordance.acc, (4.0 + 3.0) / 8);
  EXPECT_DOUBLE_EQ(*r.poses.mcr, 1.0);  // one pair with truth, prediction 1 cm away
}

TEST(Report, SaysWhatConsistentMeansForFunctionWordsWithoutAGraspRegionOfTheirOwn) {
  TempDir dir;
  {
    const Report r = ComputeReport(LoadReportInputs(MakeStore(dir)));
    EXPECT_TRUE(r.grasp_region_is_region.empty());  // cut's grasp region is the handle
    EXPECT_EQ(SummaryMarkdown(r).find("without a separate grasp region"), std::string::npos);
  }
  // As a 3DAP import labels it: one region per word, so cut's grasp region is the blade.
  ResultsStore store(MakeStore(dir), ResultsStore::Mode::kReadWrite);
  AffordanceMapRecord cut{"knife_1",    "cut", AffordanceKind::kFunction,
                          {0, 0, 1, 1}, {},    {0, 0, 1, 0},
                          {0, 0, 1, 0}, {},    {}};
  store.PutAffordanceMap(store.FindRun("").id, cut);
  const Report r = ComputeReport(LoadReportInputs(dir / "results.sqlite"));
  EXPECT_EQ(r.grasp_region_is_region, std::set<std::string>{"cut"});
  const nlohmann::json j = nlohmann::json::parse(ReportJson(r));
  EXPECT_EQ(j["affordances"][0]["text"], "cut");
  EXPECT_EQ(j["affordances"][0]["grasp_region_is_region"], true);
  EXPECT_EQ(j["affordances"][1]["grasp_region_is_region"], false);
  for (const std::string& text : {SummaryMarkdown(r), ReportHtml(r, {})}) {
    EXPECT_NE(text.find("without a separate grasp region in their labels (cut;"),
              std::string::npos);
  }
}

TEST(Report, WritesJsonCsvMarkdownAndHtmlWithARowPerAffordance) {
  TempDir dir;
  const Report r = ComputeReport(LoadReportInputs(MakeStore(dir)));
  const std::string out = dir / "report";
  WriteReport(r,
              {{"Sample grasps", "mug_1 · grasp the handle", "green: success", "\x89PNG fake",
                "legend text"}},
              out);

  const nlohmann::json j = nlohmann::json::parse(Slurp(out + "/report.json"));
  ASSERT_EQ(j["affordances"].size(), 2u);
  for (const auto& a : j["affordances"]) {
    for (const char* key :
         {"success_rate", "consistent_success_rate", "contact_in_pred", "contact_in_gt"}) {
      ASSERT_TRUE(a[key].is_number()) << key;
      EXPECT_GE(a[key].get<double>(), 0.0);
      EXPECT_LE(a[key].get<double>(), 1.0);
    }
    EXPECT_GT(a["trials"].get<int>(), 0);
  }
  EXPECT_EQ(j["affordances"][1]["text"], "grasp the handle");

  const std::string html = Slurp(out + "/report.html");
  for (const char* text : {"grasp the handle", "cut"}) {
    EXPECT_NE(html.find(std::string("<tr><td class='name'>") + text + "</td><td>"),
              std::string::npos)
        << text;
  }
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("data:image/png;base64," + Base64Encode("\x89PNG fake")), std::string::npos);
  EXPECT_EQ(html.find("http://"), html.find("http://www.w3.org/2000/svg"));  // no network refs
  EXPECT_EQ(html.find("https://"), std::string::npos);

  const std::string csv = Slurp(out + "/trials.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 7);  // header + 6 trials
  EXPECT_NE(Slurp(out + "/summary.md").find("| grasp the handle | 3 | 66.7%"), std::string::npos);
}

TEST(Report, WithoutFunctionV1NoReportShowsFunctionalSuccess) {
  TempDir dir;
  const Report r = ComputeReport(LoadReportInputs(MakeStore(dir)));
  EXPECT_FALSE(r.function_enabled);
  EXPECT_EQ(r.by_affordance[0].functional_success.n, 0);
  const nlohmann::json j = nlohmann::json::parse(ReportJson(r));
  EXPECT_EQ(j["function_v1"], false);
  EXPECT_FALSE(j["affordances"][0].contains("functional_success_rate"));
  EXPECT_EQ(TrialsCsv(r).find("functional"), std::string::npos);
  EXPECT_EQ(TrialsCsv(r).find("function_test"), std::string::npos);
  EXPECT_EQ(SummaryMarkdown(r).find("unctional"), std::string::npos);
  EXPECT_EQ(ReportHtml(r, {}).find("unctional"), std::string::npos);
}

// A run of [raw, evaluator]: the main tables are raw's, and every format adds the selections
// side by side with their rates, Wilson intervals and median detection time per object.
TEST(Report, ARunWithTwoSelectionsShowsThemSideBySide) {
  TempDir dir;
  const std::string path = dir / "results.sqlite";
  {
    ResultsStore store(path);
    RunInfo info = TestRun();
    info.selections = {kSelectionRaw, kSelectionEvaluator};
    const int64_t run = store.OpenRun(info);
    const std::vector<Eigen::Vector3f> points = {{0, 0, 0}, {0.01f, 0, 0}};
    for (const std::string object : {"mug_1", "mug_2"}) {
      store.PutObjectCloud(run, {object, "mug", points});
      for (const std::string selection : {kSelectionRaw, kSelectionEvaluator}) {
        AffordanceMapRecord m;
        m.object_id = object;
        m.text = "grasp";
        m.predicted = {1, 0};
        m.gt_region = m.gt_grasp_region = {1, 1};
        m.selection = selection;
        m.predicted_poses = {Pose7{0, 0, 0, 1, 0, 0, 0.1}, Pose7{0, 0, 0, 1, 0, 0, 0.2}};
        if (selection == kSelectionEvaluator) {
          m.pose_scores = {0.75f, 0.25f};
          m.pose_collides = {0, 1};
          m.candidates = 8;
          m.collision_dropped = 5;
        }
        store.PutAffordanceMap(run, m);
        // raw: 1 of 2 held per object; evaluator: both.
        for (int i = 0; i < 2; ++i) {
          TrialRecord t = testing::TestTrial(run, object, "grasp", i);
          t.key.selection = selection;
          t.outcome = selection == kSelectionRaw && i == 1 ? kOutcomeSlipped : kOutcomeSuccess;
          store.InsertTrial(t);
        }
      }
      store.PutDetectionTime(run, {object, kSelectionRaw, object == "mug_1" ? 10.0 : 20.0, 9});
      store.PutDetectionTime(run, {object, kSelectionEvaluator, object == "mug_1" ? 30 : 50.0, 9});
    }
  }
  const Report r = ComputeReport(LoadReportInputs(path));
  ASSERT_TRUE(r.multi_selection());
  EXPECT_EQ(r.overall.trials, 4);  // raw's
  EXPECT_EQ(r.overall.success.k, 2);
  EXPECT_EQ(r.affordance.pairs, 2);  // each map once
  ASSERT_EQ(r.by_selection.size(), 2u);
  const SelectionReport& raw = r.by_selection[0];
  const SelectionReport& evaluator = r.by_selection[1];
  EXPECT_EQ(raw.selection, "raw");
  EXPECT_EQ(raw.overall.success.k, 2);
  EXPECT_EQ(raw.overall.success.n, 4);
  EXPECT_DOUBLE_EQ(*raw.detect_ms_median, 15.0);
  EXPECT_EQ(raw.candidates, 0);
  EXPECT_FALSE(raw.mean_pose_score.has_value());
  EXPECT_EQ(evaluator.overall.success.k, 4);
  EXPECT_NEAR(evaluator.overall.success.lo, 0.5101, 1e-4);  // Wilson 4/4
  EXPECT_DOUBLE_EQ(*evaluator.detect_ms_median, 40.0);
  EXPECT_EQ(evaluator.objects_detected, 2);
  EXPECT_EQ(evaluator.candidates, 16);
  EXPECT_EQ(evaluator.collision_dropped, 10);
  EXPECT_EQ(evaluator.returned_colliding, 2);
  EXPECT_DOUBLE_EQ(*evaluator.mean_pose_score, 0.5);
  ASSERT_EQ(evaluator.by_affordance.size(), 1u);
  EXPECT_EQ(evaluator.by_affordance[0].trials, 4);

  const nlohmann::json j = nlohmann::json::parse(ReportJson(r));
  EXPECT_EQ(j["primary_selection"], "raw");
  ASSERT_EQ(j["selections"].size(), 2u);
  EXPECT_EQ(j["selections"][1]["selection"], "evaluator");
  EXPECT_EQ(j["selections"][1]["affordances"][0]["success_rate"], 1.0);
  EXPECT_EQ(j["selections"][1]["detect_ms_median_per_object"], 40.0);
  EXPECT_EQ(j["selections"][0]["affordances"][0]["success_rate"], 0.5);
  const std::string md = SummaryMarkdown(r);
  EXPECT_NE(md.find("## Pose selections side by side"), std::string::npos) << md;
  EXPECT_NE(md.find("| grasp | 4 | 50.0% | [15.0, 85.0] | 0.0% | [0.0, 49.0] | 4 | 100.0% | "
                    "[51.0, 100.0] |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| evaluator | 2 | 40.0 | 16 | 10 | 2 | 0.500 |"), std::string::npos) << md;
  const std::string html = ReportHtml(r, {});
  EXPECT_NE(html.find("id='selections'"), std::string::npos);
  EXPECT_NE(html.find("<td class='name'>evaluator</td><td>2</td><td>40.0</td>"), std::string::npos);
  const std::string csv = TrialsCsv(r);
  EXPECT_NE(csv.find(",selection\n"), std::string::npos);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 9);  // header + 8 trials
  EXPECT_NE(csv.find(",evaluator\n"), std::string::npos);

  // A single-selection run's report shows none of it.
  TempDir other;
  const Report single = ComputeReport(LoadReportInputs(MakeStore(other)));
  EXPECT_FALSE(single.multi_selection());
  EXPECT_FALSE(nlohmann::json::parse(ReportJson(single)).contains("selections"));
  EXPECT_EQ(SummaryMarkdown(single).find("selection"), std::string::npos);
  EXPECT_EQ(TrialsCsv(single).find("selection"), std::string::npos);
  EXPECT_EQ(ReportHtml(single, {}).find("selections"), std::string::npos);
}

TEST(Report, WithFunctionV1EveryFormatShowsFunctionalSuccessAndWhyTestsFailed) {
  TempDir dir;
  const Report r = ComputeReport(LoadReportInputs(MakeStore(dir, true)));
  ASSERT_TRUE(r.function_enabled);
  const GroupStats& cut = r.by_affordance[0];
  const GroupStats& grasp = r.by_affordance[1];
  // cut: held once on the handle (consistent) but the test failed obstructed; the other two
  // never held, so they were not tested. Denominator: all three trials.
  EXPECT_EQ(cut.success.k, 1);
  EXPECT_EQ(cut.consistent_success.k, 1);
  EXPECT_EQ(cut.functional_success.k, 0);
  EXPECT_EQ(cut.functional_success.n, 3);
  EXPECT_EQ(cut.functional_outcomes.at("fail_obstructed"), 1);
  EXPECT_EQ(cut.functional_outcomes.at("not_tested"), 2);
  // grasp-type: functional success is consistent success; the held off-region grasp says so.
  EXPECT_EQ(grasp.functional_success.k, grasp.consistent_success.k);
  EXPECT_EQ(grasp.functional_success.n, 3);
  EXPECT_EQ(grasp.functional_outcomes.at("pass"), 1);
  EXPECT_EQ(grasp.functional_outcomes.at("fail_off_region"), 1);
  EXPECT_EQ(grasp.functional_outcomes.at("not_tested"), 1);
  EXPECT_EQ(r.overall.functional_success.k, 1);
  EXPECT_EQ(r.overall.functional_success.n, 6);

  const nlohmann::json j = nlohmann::json::parse(ReportJson(r));
  EXPECT_EQ(j["function_v1"], true);
  EXPECT_EQ(j["affordances"][0]["functional_success_rate"], 0.0);
  EXPECT_EQ(j["affordances"][0]["functional_tested"], 3);
  EXPECT_EQ(j["affordances"][0]["functional_outcomes"]["fail_obstructed"], 1);
  EXPECT_DOUBLE_EQ(j["affordances"][1]["functional_success_rate"].get<double>(), 1.0 / 3);
  EXPECT_TRUE(j["affordances"][1]["functional_success_wilson95"].is_array());

  const std::string csv = TrialsCsv(r);
  EXPECT_NE(csv.find(",steps,function_test,functional_outcome,function_clearance_m,"
                     "functional_verdict,functional_success\n"),
            std::string::npos);
  EXPECT_NE(csv.find(",cut,fail_obstructed,0.004000,fail_obstructed,0\n"), std::string::npos);
  EXPECT_NE(csv.find(",grasp-type,not_tested,,fail_off_region,0\n"), std::string::npos);

  const std::string md = SummaryMarkdown(r);
  EXPECT_NE(md.find("| consistent | 95% | functional | 95% |"), std::string::npos);
  EXPECT_NE(md.find("| cut | 3 | 33.3% | [6.1, 79.2] | 33.3% | [6.1, 79.2] | 0.0% | [0.0, 56.1] |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("functional success 16.7%"), std::string::npos);
  EXPECT_NE(md.find("| cut | 0 | 0 | 1 | 0 | 2 |"), std::string::npos) << md;

  const std::string html = ReportHtml(r, {});
  EXPECT_NE(html.find("functional success <span class='ci'>[95%]</span>"), std::string::npos);
  EXPECT_NE(html.find("<h2>Functional outcomes (function-v1)</h2>"), std::string::npos);
  EXPECT_NE(html.find("cut: fail_obstructed 1/3"), std::string::npos);
}

TEST(Report, ARunWithoutTrialsStillWritesEveryFile) {
  TempDir dir;
  const std::string path = dir / "empty.sqlite";
  {
    ResultsStore store(path);
    store.OpenRun(TestRun());
  }
  const Report r = ComputeReport(LoadReportInputs(path));
  WriteReport(r, {}, dir / "out");
  const nlohmann::json j = nlohmann::json::parse(Slurp(dir / "out/report.json"));
  EXPECT_TRUE(j["affordances"].empty());
  EXPECT_TRUE(j["overall"]["success_rate"].is_null());
  EXPECT_NE(Slurp(dir / "out/report.html").find("</html>"), std::string::npos);
}

TEST(Report, StoreWithoutRunsIsAnInputError) {
  TempDir dir;
  { ResultsStore store(dir / "r.sqlite"); }
  EXPECT_THROW(LoadReportInputs(dir / "r.sqlite"), InputError);
}

TEST(Report, MissingStoreIsAnInputError) {
  TempDir dir;
  EXPECT_THROW(LoadReportInputs(dir / "nope.sqlite"), InputError);
}

TEST(Base64, EncodesWithPadding) {
  EXPECT_EQ(Base64Encode("Man"), "TWFu");
  EXPECT_EQ(Base64Encode("Ma"), "TWE=");
  EXPECT_EQ(Base64Encode("M"), "TQ==");
  EXPECT_EQ(Base64Encode(""), "");
}

TEST(HtmlEscape, EscapesMarkup) {
  EXPECT_EQ(HtmlEscape("<a & 'b'>"), "&lt;a &amp; &#39;b&#39;&gt;");
}

}  // namespace
}  // namespace affordbench::metrics
