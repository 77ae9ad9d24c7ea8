#include "affordbench/metrics/records.h"

#include "affordbench/core/error.h"

namespace affordbench::metrics {

const std::vector<std::string>& KnownOutcomes() {
  static const std::vector<std::string> outcomes = {kOutcomeSuccess, kOutcomeSlipped, kOutcomeEmpty,
                                                    kOutcomeCollisionAtSpawn, kOutcomeUnstable};
  return outcomes;
}

const std::vector<std::string>& KnownFunctionalOutcomes() {
  static const std::vector<std::string> outcomes = {
      kFunctionalPass, kFunctionalFailDropped, kFunctionalFailObstructed, kFunctionalNotTested};
  return outcomes;
}

Rgb8 OutcomeColour(const std::string& outcome) {
  if (outcome == kOutcomeSuccess) return {46, 158, 68};
  if (outcome == kOutcomeSlipped) return {240, 160, 32};
  if (outcome == kOutcomeEmpty) return {120, 128, 146};
  if (outcome == kOutcomeCollisionAtSpawn) return {214, 66, 58};
  if (outcome == kOutcomeUnstable) return {142, 68, 173};
  return {60, 60, 60};
}

const char* AffordanceKindName(AffordanceKind kind) {
  return kind == AffordanceKind::kGrasp ? "grasp" : "function";
}

AffordanceKind ParseAffordanceKind(const std::string& text, const std::string& source) {
  if (text == "grasp") return AffordanceKind::kGrasp;
  if (text == "function") return AffordanceKind::kFunction;
  throw InputError(source, "kind",
                   "'" + text + "' is not an affordance kind; expected grasp or function");
}

bool IsRawOnly(const std::vector<std::string>& selections) {
  for (const std::string& s : selections) {
    if (s != kSelectionRaw) return false;
  }
  return true;
}

int ObjectCheckRecord::warnings() const {
  int n = 0;
  for (const ObjectNoteRecord& note : notes) n += note.level == "warning";
  return n;
}

}  // namespace affordbench::metrics
