// Layout of a figure strip. Labels are drawn into a panel-wide band image first, so a long label
// is clipped at its own panel instead of running into the neighbour's.
#include "render/strip.hpp"

#include "engine/types.hpp"
#include "render/font.hpp"

#include <algorithm>

namespace psm::render {

Image compose_strip(const std::vector<Image>& panels, const std::vector<std::string>& labels,
                    const Image& legend, const StripParams& p) {
  if (panels.empty()) throw InvalidInput("compose_strip: no panels");
  if (!labels.empty() && labels.size() != panels.size())
    throw InvalidInput("compose_strip: " + std::to_string(labels.size()) + " labels for " +
                       std::to_string(panels.size()) + " panels");
  const int gap = std::max(p.gap, 0), scale = std::max(p.label_scale, 1);
  const bool any_label =
      std::any_of(labels.begin(), labels.end(), [](const std::string& s) { return !s.empty(); });
  const int label_h = any_label ? text_height(scale) + gap / 2 : 0;
  int width = gap, panel_h = 0;
  for (const Image& im : panels) {
    width += im.width + gap;
    panel_h = std::max(panel_h, im.height);
  }
  width = std::max(width, legend.width + 2 * gap);
  const int legend_h = legend.empty() ? 0 : legend.height + gap;
  Image out(width, gap + label_h + panel_h + gap + legend_h, p.background);

  int x = gap;
  for (std::size_t k = 0; k < panels.size(); ++k) {
    const Image& im = panels[k];
    if (any_label && !labels[k].empty()) {
      Image band(im.width, text_height(scale), p.background);
      draw_text(band, (im.width - text_width(labels[k], scale)) / 2, 0, labels[k], p.text_color,
                scale);
      blit(out, band, x, gap);
    }
    blit(out, im, x, gap + label_h);
    x += im.width + gap;
  }
  if (!legend.empty()) blit(out, legend, (width - legend.width) / 2, gap + label_h + panel_h + gap);
  return out;
}

}  // namespace psm::render
