// WordNet-grounded text encoder (see text_encoder.h for the recipe).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "affordbench/core/error.h"
#include "affordbench/core/random.h"
#include "affordbench/engine/text_encoder.h"

// wn.h defines many short macros; include it last.
#include <wn.h>

namespace affordbench::engine {
namespace {

constexpr uint64_t kEncoderSeed = 0x3DA9'0001ULL;
constexpr double kNgramWeightKnown = 0.15;  // lexical component of a word WordNet knows
constexpr double kHypernymDecay = 0.5;      // per hypernym level
constexpr int kHypernymDepth = 3;
constexpr double kDerivationWeight = 0.5;  // verb <-> noun of the same act
constexpr int kMaxSensesPerPos = 6;

// The WordNet C library keeps global state (open files, static buffers).
std::mutex& WordNetMutex() {
  static std::mutex mutex;
  return mutex;
}

const std::set<std::string>& StopWords() {
  static const std::set<std::string> words = {
      "a",    "an",  "the",   "of",     "for",       "with",   "by",   "on",   "in",   "at",
      "it",   "its", "this",  "that",   "and",       "or",     "from", "into", "onto", "up",
      "some", "one", "thing", "object", "something", "please", "can",  "you",  "me"};
  return words;
}

std::vector<std::string> Tokenize(const std::string& text) {
  std::vector<std::string> tokens;
  std::string current;
  for (char ch : text) {
    const unsigned char c = static_cast<unsigned char>(ch);
    if (std::isalnum(c)) {
      current.push_back(static_cast<char>(std::tolower(c)));
    } else if (!current.empty()) {
      tokens.push_back(current);
      current.clear();
    }
  }
  if (!current.empty()) tokens.push_back(current);
  return tokens;
}

void AddScaled(std::vector<double>& acc, const std::vector<double>& v, double w) {
  for (size_t i = 0; i < acc.size(); ++i) acc[i] += w * v[i];
}

double Norm(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x * x;
  return std::sqrt(s);
}

class WordNetTextEncoder final : public TextEncoder {
 public:
  explicit WordNetTextEncoder(int dim) : dim_(dim) {
    if (dim < 8) throw InputError("", "text_encoder", "WordNet encoder width must be >= 8");
    std::lock_guard<std::mutex> lock(WordNetMutex());
    if (wninit() != 0) {
      throw InputError("/usr/share/wordnet", "",
                       "cannot open the WordNet database; install wordnet-base (or set "
                       "WNSEARCHDIR)");
    }
  }

  std::string id() const override { return "wordnet-v1-d" + std::to_string(dim_); }
  int dim() const override { return dim_; }

  std::vector<std::vector<float>> Encode(const std::vector<std::string>& texts) const override {
    std::vector<std::vector<float>> out;
    out.reserve(texts.size());
    for (const std::string& text : texts) out.push_back(EncodeOne(text));
    return out;
  }

 private:
  struct WordInfo {
    std::vector<double> vec;  // unit, or all zero
    bool is_verb = false;
  };

  std::vector<float> EncodeOne(const std::string& text) const {
    std::lock_guard<std::mutex> lock(WordNetMutex());
    auto cached = cache_.find(text);
    if (cached != cache_.end()) return cached->second;

    std::vector<std::string> tokens = Tokenize(text);
    std::vector<double> acc(dim_, 0.0);
    double clause_weight = 1.0;
    bool any = false;
    for (const std::string& token : tokens) {
      if (token == "to" || token == "so" || token == "then") {
        clause_weight = 0.7;  // purpose clause: "grasp to pour"
        continue;
      }
      if (StopWords().count(token)) continue;
      const WordInfo& word = WordLocked(token);
      AddScaled(acc, word.vec, clause_weight * (word.is_verb ? 1.0 : 0.6));
      any = true;
    }
    if (!any) {
      // Only stop words (or nothing): fall back to the lexical form of the whole text.
      AddScaled(acc, Ngrams(text.empty() ? std::string("<empty>") : text), 1.0);
    }
    const double n = Norm(acc);
    std::vector<float> result(dim_);
    for (int i = 0; i < dim_; ++i) result[i] = static_cast<float>(n > 0 ? acc[i] / n : 0.0);
    cache_.emplace(text, result);
    return result;
  }

  // Requires the WordNet mutex.
  const WordInfo& WordLocked(const std::string& token) const {
    auto it = words_.find(token);
    if (it != words_.end()) return it->second;
    WordInfo info;
    std::vector<double> sem(dim_, 0.0);
    bool known = false;
    for (int pos : {VERB, NOUN}) {
      std::vector<std::string> bases = BaseForms(token, pos);
      std::set<unsigned long> seen;
      for (const std::string& base : bases) {
        std::vector<char> buf(base.begin(), base.end());
        buf.push_back('\0');
        IndexPtr index = index_lookup(buf.data(), pos);
        if (!index) continue;
        known = true;
        if (pos == VERB) info.is_verb = true;
        const int senses = std::min(index->off_cnt, kMaxSensesPerPos);
        for (int r = 0; r < senses; ++r) {
          const unsigned long offset = index->offset[r];
          if (!seen.insert(offset).second) continue;
          AddSynsetTree(sem, pos, offset, 1.0 / (1.0 + 0.5 * r), 0);
        }
        free_index(index);
      }
    }
    const double n = Norm(sem);
    std::vector<double> vec(dim_, 0.0);
    if (known && n > 0) {
      AddScaled(vec, sem, 1.0 / n);
      AddScaled(vec, Ngrams(token), kNgramWeightKnown);
    } else {
      vec = Ngrams(token);
    }
    const double m = Norm(vec);
    if (m > 0)
      for (double& x : vec) x /= m;
    info.vec = std::move(vec);
    return words_.emplace(token, std::move(info)).first->second;
  }

  // The token itself plus every base form morphstr yields. Requires the mutex.
  static std::vector<std::string> BaseForms(const std::string& token, int pos) {
    std::vector<std::string> forms = {token};
    std::vector<char> buf(token.begin(), token.end());
    buf.push_back('\0');
    // morphstr returns a static buffer: copy at once. Later calls with NULL continue.
    for (char* base = morphstr(buf.data(), pos); base != nullptr; base = morphstr(nullptr, pos)) {
      std::string s(base);
      if (std::find(forms.begin(), forms.end(), s) == forms.end()) forms.push_back(s);
    }
    return forms;
  }

  // Adds the synset's vector, its hypernyms' (decaying) and, for a word's own senses, its
  // derivationally related synsets (verb grasp <-> noun grasp). Requires the mutex.
  void AddSynsetTree(std::vector<double>& acc, int pos, unsigned long offset, double weight,
                     int depth) const {
    std::vector<std::pair<int, unsigned long>> parents, derived;
    int lexfile = -1;
    {
      char empty[1] = {'\0'};
      SynsetPtr synset = read_synset(pos, static_cast<long>(offset), empty);
      if (!synset) return;
      lexfile = synset->fnum;
      for (int i = 0; i < synset->ptrcount; ++i) {
        const auto target =
            std::make_pair(synset->ppos[i], static_cast<unsigned long>(synset->ptroff[i]));
        if (synset->ptrtyp[i] == HYPERPTR || synset->ptrtyp[i] == INSTANCE) {
          parents.push_back(target);
        } else if (synset->ptrtyp[i] == DERIVATION && depth == 0) {
          derived.push_back(target);
        }
      }
      free_synset(synset);
    }
    if (depth == 0) weight *= DomainWeight(lexfile);
    AddScaled(acc, SynsetVector(pos, offset), weight);
    if (depth >= kHypernymDepth) return;
    for (const auto& [ppos, poff] : parents) {
      AddSynsetTree(acc, ppos, poff, weight * kHypernymDecay, depth + 1);
    }
    std::sort(derived.begin(), derived.end());
    derived.erase(std::unique(derived.begin(), derived.end()), derived.end());
    for (const auto& [ppos, poff] : derived) {
      AddSynsetTree(acc, ppos, poff, weight * kDerivationWeight, depth + 1);
    }
  }

  // Affordance texts are about physical manipulation: senses from WordNet's lexicographer
  // files for acts, artifacts, body, objects, shapes and contact/motion/change/possession
  // verbs weigh 1; abstract senses (cognition, communication, emotion, ...) weigh 0.25.
  static double DomainWeight(int lexfile) {
    switch (lexfile) {
      case 4:
      case 6:
      case 8:
      case 17:
      case 25:  // noun.act/artifact/body/...
      case 29:
      case 30:
      case 35:
      case 36:
      case 38:
      case 40:  // verb.body/change/contact/...
        return 1.0;
      default:
        return 0.25;
    }
  }

  std::vector<double> SynsetVector(int pos, unsigned long offset) const {
    return RandomUnit(DeriveSeed(kEncoderSeed, {static_cast<uint64_t>(pos), offset}));
  }

  std::vector<double> Ngrams(const std::string& word) const {
    const std::string padded = "<" + word + ">";
    std::vector<double> acc(dim_, 0.0);
    if (padded.size() < 3) return acc;
    for (size_t i = 0; i + 3 <= padded.size(); ++i) {
      AddScaled(acc, RandomUnit(DeriveSeed(kEncoderSeed, {HashString(padded.substr(i, 3))})), 1.0);
    }
    const double n = Norm(acc);
    if (n > 0)
      for (double& x : acc) x /= n;
    return acc;
  }

  std::vector<double> RandomUnit(uint64_t seed) const {
    Rng rng(seed);
    std::vector<double> v(dim_);
    for (double& x : v) x = rng.Normal();
    const double n = Norm(v);
    for (double& x : v) x /= n;
    return v;
  }

  int dim_;
  mutable std::map<std::string, WordInfo> words_;            // guarded by WordNetMutex()
  mutable std::map<std::string, std::vector<float>> cache_;  // guarded by WordNetMutex()
};

}  // namespace

std::shared_ptr<const TextEncoder> MakeWordNetTextEncoder(int dim) {
  return std::make_shared<WordNetTextEncoder>(dim);
}

std::shared_ptr<const TextEncoder> MakeTextEncoder(const std::string& id,
                                                   const std::string& source) {
  const std::string prefix = "wordnet-v1-d";
  if (id.rfind(prefix, 0) == 0) {
    const std::string digits = id.substr(prefix.size());
    if (!digits.empty() && std::all_of(digits.begin(), digits.end(), ::isdigit) &&
        digits.size() < 6) {
      return MakeWordNetTextEncoder(std::stoi(digits));
    }
  }
  throw InputError(source, "text_encoder",
                   "unknown text encoder '" + id +
                       "'; this build provides 'wordnet-v1-d<width>' (e.g. wordnet-v1-d256)");
}

double CosineSimilarity(const std::vector<float>& a, const std::vector<float>& b) {
  double ab = 0, aa = 0, bb = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    ab += double(a[i]) * b[i];
    aa += double(a[i]) * a[i];
    bb += double(b[i]) * b[i];
  }
  return (aa > 0 && bb > 0) ? ab / std::sqrt(aa * bb) : 0.0;
}

}  // namespace affordbench::engine
