#include "affordbench/metrics/records.h"

#include "affordbench/core/error.h"

namespace affordbench::metrics {

const std::vector<std::string>& KnownOutcomes() {
  static const std::vector<std::string> outcomes = {kOutcomeSuccess, kOutcomeSlipped, kOutcomeEmpty,
                                                    kOutcomeCollisionAtSpawn, kOutcomeUnstable};
  return outcomes;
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

}  // namespace affordbench::metrics
