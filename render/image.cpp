// Pixel access and copying for Image; nothing here is on the rasteriser's hot path.
#include "render/image.hpp"

#include <algorithm>
#include <cassert>
#include <cstring>

namespace psm::render {

Image::Image(int w, int h, Rgb fill) : width(std::max(w, 0)), height(std::max(h, 0)) {
  pixels.resize(std::size_t(width) * std::size_t(height) * 3);
  for (std::size_t i = 0; i < pixels.size(); i += 3) {
    pixels[i] = fill.r;
    pixels[i + 1] = fill.g;
    pixels[i + 2] = fill.b;
  }
}

Rgb Image::at(int x, int y) const {
  assert(x >= 0 && x < width && y >= 0 && y < height);
  const std::size_t i = (std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3;
  return {pixels[i], pixels[i + 1], pixels[i + 2]};
}

void Image::set(int x, int y, Rgb c) {
  if (x < 0 || x >= width || y < 0 || y >= height) return;
  const std::size_t i = (std::size_t(y) * std::size_t(width) + std::size_t(x)) * 3;
  pixels[i] = c.r;
  pixels[i + 1] = c.g;
  pixels[i + 2] = c.b;
}

void Image::fill_rect(int x0, int y0, int w, int h, Rgb c) {
  const int xa = std::max(x0, 0), xb = std::min(x0 + w, width);
  const int ya = std::max(y0, 0), yb = std::min(y0 + h, height);
  for (int y = ya; y < yb; ++y)
    for (int x = xa; x < xb; ++x) set(x, y, c);
}

void blit(Image& dst, const Image& src, int x, int y) {
  const int xa = std::max(x, 0), xb = std::min(x + src.width, dst.width);
  if (xa >= xb) return;
  for (int sy = 0; sy < src.height; ++sy) {
    const int dy = y + sy;
    if (dy < 0 || dy >= dst.height) continue;
    const std::size_t from = (std::size_t(sy) * std::size_t(src.width) + std::size_t(xa - x)) * 3;
    const std::size_t to = (std::size_t(dy) * std::size_t(dst.width) + std::size_t(xa)) * 3;
    std::memcpy(dst.pixels.data() + to, src.pixels.data() + from, std::size_t(xb - xa) * 3);
  }
}

}  // namespace psm::render
