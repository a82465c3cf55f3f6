#pragma once
// The generators live in the engine (psm demo uses them too); tests and benchmarks include this.
#include "engine/shapes.hpp"

namespace psm::shapes {

/// nf faces on random distinct vertices among [first, first + n) of s (deterministic in seed):
/// soups with edges of one to many faces, duplicate faces, several fans at a vertex.
inline void add_random_faces(Soup& s, Index first, Index n, Index nf, std::uint64_t seed) {
  for (Index f = 0; f < nf; ++f) {
    Index t[3];
    for (int k = 0; k < 3; ++k) {
      bool fresh = false;
      for (std::uint64_t r = 0; !fresh; ++r) {
        const double u = (hash_unit(seed, 3ull * (3ull * f + k) + (r << 40)) + 1) / 2;
        t[k] = first + Index(u * n) % n;
        fresh = k == 0 || (t[k] != t[0] && (k == 1 || t[k] != t[1]));
      }
    }
    s.face(t[0], t[1], t[2]);
  }
}

}  // namespace psm::shapes
