#pragma once
// Side-by-side composition of rendered panels with a label above each and an optional legend
// below: the before/after strips of the README and the quality experiment.

#include "render/image.hpp"

#include <string>
#include <vector>

namespace psm::render {

struct StripParams {
  int gap = 8;          ///< pixels between panels and around the strip, >= 0
  int label_scale = 2;  ///< font scale of the labels, >= 1 (2: 12 x 20 pixel cells)
  Rgb text_color{30, 30, 30};
  Rgb background = kWhite;
};

/// Panels left to right (top-aligned), labels centred above them (labels: empty, or one per
/// panel; an empty label leaves its slot blank; no label row at all when every label is empty),
/// then `legend` centred below when it is not empty. Labels wider than their panel are cut at
/// the panel's edges.
/// \throws InvalidInput if labels is neither empty nor panels.size() long, or panels is empty.
Image compose_strip(const std::vector<Image>& panels, const std::vector<std::string>& labels,
                    const Image& legend = {}, const StripParams& params = {});

}  // namespace psm::render
