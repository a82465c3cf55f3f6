#pragma once
// An 8-bit RGB image: what the rasteriser produces, the strip composer assembles and png.hpp
// writes. Row-major, top row first, 3 bytes per pixel (no alpha: figures go on white pages).

#include <cstddef>
#include <cstdint>
#include <vector>

namespace psm::render {

/// An 8-bit sRGB colour.
struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

inline constexpr Rgb kWhite{255, 255, 255};
inline constexpr Rgb kBlack{0, 0, 0};

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels;  ///< width*height*3 bytes: R, G, B of (x, y) at 3 (y w + x)

  Image() = default;
  /// A width x height image filled with `fill`; sizes < 0 are taken as 0.
  Image(int w, int h, Rgb fill = kWhite);

  bool empty() const { return width <= 0 || height <= 0; }
  /// The pixel at (x, y); both must be inside the image (asserted).
  Rgb at(int x, int y) const;
  /// Sets (x, y); points outside the image are ignored, so drawing code need not clip.
  void set(int x, int y, Rgb c);
  /// Fills the rectangle [x0, x0 + w) x [y0, y0 + h), clipped to the image.
  void fill_rect(int x0, int y0, int w, int h, Rgb c);

  friend bool operator==(const Image&, const Image&) = default;
};

/// Copies `src` into `dst` with its top-left corner at (x, y), clipped to `dst`.
void blit(Image& dst, const Image& src, int x, int y);

}  // namespace psm::render
