// Writes URDFs of random serial chains for model tests, independent of the shipped arm models.
#pragma once

#include <string>

namespace suture::test_support {

struct RandomChainOptions {
  int joints = 6;
  unsigned seed = 1;
  bool with_prismatic = true;
  bool with_fixed_mass = true;   // a massive link on a fixed joint, to exercise inertia folding
};

// URDF text of a chain "base -> l1 ... ln -> tip" with random joint origins, axes and inertias.
std::string random_chain_urdf(const RandomChainOptions& options);

// Writes text to a fresh file under the temp directory and returns its path.
std::string write_temp_file(const std::string& stem, const std::string& text);

}  // namespace suture::test_support
