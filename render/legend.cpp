// The legend of a colour-mapped figure, drawn from the same map_color() the rasteriser uses, so
// the bar and the surface can never disagree.
#include "render/legend.hpp"

#include "render/font.hpp"

#include <algorithm>
#include <cstdio>

namespace psm::render {
namespace {

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v == 0 ? 0.0 : v);  // no "-0"
  return buf;
}

}  // namespace

Image draw_legend(ColorMap map, double lo, double hi, const std::string& title,
                  const LegendParams& p) {
  const int scale = std::max(p.text_scale, 1), th = text_height(scale), pad = 2 * scale;
  const int width = std::max(p.width, 40), bar_h = std::max(p.bar_height, 1);
  Image img(width, th + pad + bar_h + pad + th, p.background);
  draw_text(img, (width - text_width(title, scale)) / 2, 0, title, p.text_color, scale);

  const std::string left = number(lo), mid = number(0.5 * (lo + hi)), right = number(hi);
  // The bar is inset by half the widest end label so the labels centred on its ends fit.
  const int inset = std::max(text_width(left, scale), text_width(right, scale)) / 2 + 1;
  const int x0 = inset, x1 = std::max(width - inset, x0 + 2), y0 = th + pad;
  for (int x = x0; x < x1; ++x) {
    const Rgb c = map_color(map, double(x - x0) / double(x1 - 1 - x0));
    img.fill_rect(x, y0, 1, bar_h, c);
  }
  // A thin frame, so the light middle of the diverging map does not dissolve into the page.
  img.fill_rect(x0 - 1, y0 - 1, x1 - x0 + 2, 1, p.text_color);
  img.fill_rect(x0 - 1, y0 + bar_h, x1 - x0 + 2, 1, p.text_color);
  img.fill_rect(x0 - 1, y0, 1, bar_h, p.text_color);
  img.fill_rect(x1, y0, 1, bar_h, p.text_color);

  const int ty = y0 + bar_h + pad;
  auto centred = [&](const std::string& s, int cx) {
    const int w = text_width(s, scale);
    // Within the legend where it fits (std::clamp with lo > hi is undefined for a wider label).
    draw_text(img, std::max(0, std::min(cx - w / 2, width - w)), ty, s, p.text_color, scale);
  };
  centred(left, x0);
  centred(mid, (x0 + x1) / 2);
  centred(right, x1);
  return img;
}

}  // namespace psm::render
