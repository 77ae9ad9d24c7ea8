// Text encoders: affordance texts -> fixed-size float embeddings, frozen (never trained), as
// CLIP is in 3DAPNet. Nothing outside an encoder may assume how it works; a checkpoint stores
// the encoder's id() and is only loaded with an encoder of the same id.
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace affordbench::engine {

class TextEncoder {
 public:
  virtual ~TextEncoder() = default;
  // Stable identifier written into checkpoints, e.g. "wordnet-v1-d256".
  virtual std::string id() const = 0;
  // Embedding width.
  virtual int dim() const = 0;
  // One embedding (dim() floats) per text. Deterministic; thread-safe.
  virtual std::vector<std::vector<float>> Encode(const std::vector<std::string>& texts) const = 0;
};

// The default offline encoder, grounded in WordNet 3.0 (/usr/share/wordnet):
//  - words are lower-cased and split on non-alphanumerics ("wrap_grasp" = "wrap grasp");
//    stop words ("the", "a", ...) drop;
//  - each word and its base forms (morphstr) map to their noun and verb senses, weighted by
//    sense rank and by domain (manipulation senses 1, abstract ones 0.25). Each sense adds a
//    fixed pseudo-random unit vector seeded by (part of speech, synset offset), plus its
//    hypernyms (3 levels, x0.5 each) and derivationally related senses (x0.5), so words that
//    share senses or ancestors (grip, hold, grasp) land near each other;
//  - every word also adds hashed character 3-grams (small weight), which are the whole
//    embedding of a word WordNet does not know;
//  - a phrase is the weighted sum of its words: the head clause weighs 1, a purpose clause
//    after "to" ("grasp to pour": "pour") 0.7; verbs weigh 1, other words 0.6.
// The result is L2-normalised. Thread-safe (the WordNet C library is not: one mutex guards it)
// and cached per text. Throws InputError if the WordNet database cannot be opened.
std::shared_ptr<const TextEncoder> MakeWordNetTextEncoder(int dim = 256);

// Builds the encoder a checkpoint names. Throws InputError(source, "text_encoder", ...) for
// unknown ids (e.g. a CLIP tower this build does not provide).
std::shared_ptr<const TextEncoder> MakeTextEncoder(const std::string& id,
                                                   const std::string& source = "");

// Cosine similarity of two embeddings (for tests and diagnostics).
double CosineSimilarity(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace affordbench::engine
