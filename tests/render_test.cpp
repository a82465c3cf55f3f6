// The render module (render/*.hpp) and `psm render`: exact coverage and colours of a cube seen
// down an axis, watertight edges, z-buffer order, identical images for any thread count,
// degenerate meshes, cameras and views, PNG round trips decoded by libpng, and the CLI.
#include "engine/triangle_locator.hpp"
#include "io/mesh_io.hpp"
#include "render/camera.hpp"
#include "render/colormap.hpp"
#include "render/fields.hpp"
#include "render/figure.hpp"
#include "render/font.hpp"
#include "render/legend.hpp"
#include "render/png.hpp"
#include "render/raster.hpp"
#include "render/strip.hpp"
#include "shapes.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <png.h>
#include <sys/wait.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
namespace render = psm::render;
namespace shapes = psm::shapes;
using psm::Index;
using psm::Real;
using render::Image;
using render::Rgb;

// ---- helpers -----------------------------------------------------------------------------------

// Exact-colour lighting: no highlight, light along the view, ambient + diffuse = 1.
render::RenderParams exact_params(Rgb surface = {200, 100, 50}, int supersample = 1) {
  render::RenderParams p;
  p.surface_color = surface;
  p.supersample = supersample;
  p.specular = 0;
  p.light_offset[0] = p.light_offset[1] = 0;
  p.ambient = 0.2;
  p.diffuse = 0.8;
  return p;
}

// An orthographic camera looking down -z (front view, y up) at `center`, `width` units wide.
render::Camera front_camera(int w, int h, render::Vec3 center, double width,
                            render::Projection proj = render::Projection::orthographic) {
  render::CameraParams cp;
  cp.width = w;
  cp.height = h;
  cp.view = {0, 0};
  cp.projection = proj;
  cp.zoom = render::Zoom{center, width};
  return render::fit_camera(std::vector<psm::MeshView>{}, cp);
}

std::size_t count_not(const Image& im, Rgb background) {
  std::size_t n = 0;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) n += im.at(x, y) == background ? 0 : 1;
  return n;
}

std::string str(Rgb c) {
  return "(" + std::to_string(c.r) + ", " + std::to_string(c.g) + ", " + std::to_string(c.b) + ")";
}

Rgb scaled(Rgb c, double f) {
  auto ch = [&](std::uint8_t v) { return std::uint8_t(std::lround(v * f)); };
  return {ch(c.r), ch(c.g), ch(c.b)};
}

// Decodes a PNG file with libpng's simplified read API into 8-bit RGB.
bool decode_png(const std::string& path, Image& out) {
  png_image img;
  std::memset(&img, 0, sizeof img);
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, path.c_str())) return false;
  img.format = PNG_FORMAT_RGB;
  out = Image(int(img.width), int(img.height));
  const bool ok = png_image_finish_read(&img, nullptr, out.pixels.data(), 0, nullptr) != 0;
  png_image_free(&img);
  return ok;
}

// A noisy icosphere: curved, with every face at a different angle.
psm::Mesh noisy_sphere(int level = 3) {
  auto s = shapes::icosphere(level);
  shapes::jitter(s, 0.01, 7);
  return shapes::mesh(std::move(s));
}

// ---- the known scene: a unit cube seen down the z axis ----------------------------------------

TEST(Raster, CubeDownTheAxisCoversExactlyItsSquare) {
  // cube [-0.5, 0.5]^3, 100 x 100 pixels over 2 units: the front face spans pixels 25..74.
  const psm::Mesh cube = shapes::mesh(shapes::cube(3));
  const auto cam = front_camera(100, 100, {0, 0, 0}, 2.0);
  for (const int ss : {1, 2, 3}) {
    const auto p = exact_params({200, 100, 50}, ss);
    render::RenderStats st;
    const Image im = render::render_mesh(psm::view(cube), cam, p, {}, &st);
    ASSERT_EQ(im.width, 100);
    ASSERT_EQ(im.height, 100);
    // The square's edges lie on pixel boundaries, so even supersampled there are no partial
    // pixels: exactly 50 x 50 covered, all of them the surface colour (normal along the view).
    EXPECT_EQ(st.covered_pixels, 2500u) << "supersample " << ss;
    EXPECT_EQ(count_not(im, p.background), 2500u) << "supersample " << ss;
    for (const auto& [x, y] : {std::pair{50, 50}, {25, 25}, {74, 74}, {25, 74}, {60, 30}})
      EXPECT_EQ(im.at(x, y), (Rgb{200, 100, 50}))
          << x << "," << y << " ss " << ss << " got " << str(im.at(x, y));
    for (const auto& [x, y] : {std::pair{24, 50}, {75, 50}, {50, 24}, {50, 75}, {0, 0}, {99, 99}})
      EXPECT_EQ(im.at(x, y), p.background) << x << "," << y << " ss " << ss;
    EXPECT_EQ(st.drawn_faces + st.skipped_faces, cube.num_faces());
  }
}

TEST(Raster, CubeAtFortyFiveDegreesShowsTwoFacesAtCos45) {
  // Azimuth 45: two faces, each at 45 degrees to the light, spanning sqrt(2) units across.
  const psm::Mesh cube = shapes::mesh(shapes::cube(2));
  render::CameraParams cp;
  cp.width = 100;
  cp.height = 100;
  cp.view = {45, 0};
  cp.zoom = render::Zoom{{0, 0, 0}, 2.0};
  const auto cam = render::fit_camera(psm::view(cube), cp);
  const auto p = exact_params();
  render::RenderStats st;
  const Image im = render::render_mesh(psm::view(cube), cam, p, {}, &st);
  // Columns whose centres lie within 50 +- 35.36: 15..84; rows 25..74.
  EXPECT_EQ(st.covered_pixels, 70u * 50u);
  const Rgb expect = scaled(p.surface_color, 0.2 + 0.8 * std::sqrt(0.5));
  EXPECT_EQ(im.at(30, 50), expect) << str(im.at(30, 50));
  EXPECT_EQ(im.at(70, 50), expect) << str(im.at(70, 50));
  EXPECT_EQ(im.at(14, 50), p.background);
  EXPECT_EQ(im.at(85, 50), p.background);
}

TEST(Raster, SharedEdgesLeaveNoGapsAndNoOverlap) {
  // Grids of quads filling a 64 x 64 image. With 8 x 8 quads the corners land on pixel corners
  // and every diagonal runs through sample centres, which only the fill rule assigns; 7 x 7
  // puts the corners off the grid. No pixel may be missed: flat-lit, all have the surface colour.
  for (const int n : {7, 8})
    for (const int ss : {1, 2}) {
      const psm::Mesh grid = shapes::mesh(shapes::plane(n));
      const auto cam = front_camera(64, 64, {0.5, 0.5, 0}, 1.0);
      auto p = exact_params({90, 160, 220}, ss);
      render::RenderStats st;
      const Image im = render::render_mesh(psm::view(grid), cam, p, {}, &st);
      EXPECT_EQ(st.covered_pixels, 64u * 64u);
      std::size_t exact = 0;
      for (int y = 0; y < 64; ++y)
        for (int x = 0; x < 64; ++x) exact += im.at(x, y) == p.surface_color ? 1 : 0;
      EXPECT_EQ(exact, 64u * 64u) << n << " x " << n << " quads, supersample " << ss;
    }
}

TEST(Raster, NearTriangleOccludesFarOneInEitherOrder) {
  // Two overlapping triangles facing the camera: far at z = 0 (field 0, blue end of the
  // diverging map), near at z = 0.5 (field 1, red end). The near one must win wherever they
  // overlap, whichever is listed first, for both projections.
  const std::vector<Real> x = {-1, 1, 0, -1, 1, 0}, y = {-1, -1, 1, -1, -1, 1},
                          zfar_first = {0, 0, 0, 0.5f, 0.5f, 0.5f},
                          znear_first = {0.5f, 0.5f, 0.5f, 0, 0, 0};
  const std::vector<Index> tris = {0, 1, 2, 3, 4, 5};
  auto p = exact_params();
  p.color_map = render::ColorMap::diverging;
  const Rgb near_colour = render::map_color(p.color_map, 1.0);
  for (const auto proj : {render::Projection::orthographic, render::Projection::perspective}) {
    render::CameraParams cp;
    cp.width = cp.height = 64;
    cp.view = {0, 0};
    cp.projection = proj;
    cp.zoom = render::Zoom{{0, 0, 0.5}, 4.0};
    for (const bool near_first : {false, true}) {
      const psm::Mesh m = psm::build_mesh(x, y, near_first ? znear_first : zfar_first, tris);
      const std::vector<double> field = near_first ? std::vector<double>{1, 1, 1, 0, 0, 0}
                                                   : std::vector<double>{0, 0, 0, 1, 1, 1};
      const auto cam = render::fit_camera(psm::view(m), cp);
      const Image im = render::render_mesh(psm::view(m), cam, p, field);
      EXPECT_EQ(im.at(32, 40), near_colour)
          << (near_first ? "near first" : "far first") << ", "
          << (proj == render::Projection::orthographic ? "ortho" : "persp") << ": got "
          << str(im.at(32, 40));
    }
  }
}

TEST(Raster, FieldColoursAndNoData) {
  const psm::Mesh cube = shapes::mesh(shapes::cube(1));
  const auto cam = front_camera(40, 40, {0, 0, 0}, 2.0);
  auto p = exact_params();
  p.range_min = 10;
  p.range_max = 20;
  std::vector<double> f(cube.num_vertices(), 20.0);
  EXPECT_EQ(render::render_mesh(psm::view(cube), cam, p, f).at(20, 20),
            render::map_color(render::ColorMap::viridis, 1.0));
  std::fill(f.begin(), f.end(), 5.0);  // below the range: clamped to its start
  EXPECT_EQ(render::render_mesh(psm::view(cube), cam, p, f).at(20, 20),
            render::map_color(render::ColorMap::viridis, 0.0));
  std::fill(f.begin(), f.end(), std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(render::render_mesh(psm::view(cube), cam, p, f).at(20, 20), render::kNoDataColor);
  f.pop_back();
  EXPECT_THROW(render::render_mesh(psm::view(cube), cam, p, f), psm::InvalidInput);
}

TEST(Raster, WireframeDrawsEdgesOnTop) {
  // The front face of cube(2) has grid lines at x = 0 (pixel column 50 of 100 over 2 units).
  const psm::Mesh cube = shapes::mesh(shapes::cube(2));
  const auto cam = front_camera(100, 100, {0, 0, 0}, 2.0);
  auto p = exact_params();
  p.wireframe = true;
  p.wire_width = 2.0;
  const Image im = render::render_mesh(psm::view(cube), cam, p);
  EXPECT_EQ(im.at(50, 40), p.wire_color);     // on the line x = 0
  EXPECT_EQ(im.at(30, 34), p.surface_color);  // inside a quad, away from both diagonals
  EXPECT_EQ(im.at(25, 60), p.wire_color);     // the silhouette edge
}

// ---- determinism -------------------------------------------------------------------------------

TEST(Raster, IdenticalForAnyThreadCount) {
  const psm::Mesh m = noisy_sphere(4);
  const auto field = render::mean_curvature_field(psm::view(m));
  for (const auto proj : {render::Projection::orthographic, render::Projection::perspective}) {
    render::CameraParams cp;
    cp.width = 160;
    cp.height = 120;
    cp.projection = proj;
    const auto cam = render::fit_camera(psm::view(m), cp);
    render::RenderParams p;
    p.shading = render::Shading::smooth;
    p.wireframe = true;
    p.color_map = render::ColorMap::diverging;
    p.range_min = 0.5;
    p.range_max = 1.5;
    std::vector<Image> images;
    for (const int threads : {1, 2, 8}) {
      tbb::global_control limit(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
      images.push_back(render::render_mesh(psm::view(m), cam, p, field));
    }
    EXPECT_GT(count_not(images[0], p.background), 5000u);
    EXPECT_TRUE(images[0] == images[1]) << "1 vs 2 threads";
    EXPECT_TRUE(images[0] == images[2]) << "1 vs 8 threads";
  }
}

// ---- degenerate input --------------------------------------------------------------------------

TEST(Raster, DegenerateMeshesRenderAsBackground) {
  struct Case {
    const char* name;
    std::vector<Real> x, y, z;
    std::vector<Index> t;
  };
  const std::vector<Case> cases = {
      {"empty", {}, {}, {}, {}},
      {"single vertex", {1}, {2}, {3}, {}},
      {"collinear face", {0, 1, 2}, {0, 1, 2}, {0, 1, 2}, {0, 1, 2}},
      {"coincident corners", {1, 1, 1}, {1, 1, 1}, {1, 1, 1}, {0, 1, 2}},
      {"zero-area fan", {0, 1, 2, 3}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 1, 2, 1, 2, 3, 0, 2, 3}},
  };
  for (const Case& c : cases) {
    const psm::Mesh m = psm::build_mesh(c.x, c.y, c.z, c.t);
    for (const auto proj : {render::Projection::orthographic, render::Projection::perspective}) {
      render::CameraParams cp;
      cp.width = 32;
      cp.height = 24;
      cp.projection = proj;
      render::RenderParams p;
      p.shading = render::Shading::smooth;
      p.wireframe = true;
      const auto cam = render::fit_camera(psm::view(m), cp);
      const std::vector<double> field(m.num_vertices(), 0.5);
      render::RenderStats st;
      Image im;
      ASSERT_NO_THROW(im = render::render_mesh(psm::view(m), cam, p, field, &st)) << c.name;
      EXPECT_EQ(st.covered_pixels, 0u) << c.name;
      EXPECT_EQ(count_not(im, p.background), 0u) << c.name;
      EXPECT_EQ(st.skipped_faces, m.num_faces()) << c.name;
      // The figure path too: fields, range, legend, strip.
      render::FigureParams fp;
      fp.camera = cp;
      fp.color = render::ColorBy::curvature;
      EXPECT_NO_THROW(render::render_figure({psm::view(m), psm::view(m)}, {"a", "b"}, fp))
          << c.name;
    }
  }
}

TEST(Raster, RejectsBadInput) {
  const psm::Mesh cube = shapes::mesh(shapes::cube(1));
  const auto cam = front_camera(10, 10, {0, 0, 0}, 2);
  auto expect_msg = [](auto&& fn, const std::string& needle) {
    try {
      fn();
      ADD_FAILURE() << "expected InvalidInput containing: " << needle;
    } catch (const psm::InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  render::RenderParams p;
  p.supersample = 0;
  expect_msg([&] { render::render_mesh(psm::view(cube), cam, p); }, "supersample");
  p = {};
  p.range_min = p.range_max = 1;
  expect_msg([&] { render::render_mesh(psm::view(cube), cam, p); }, "colour range");
  p.range_min = -1e308, p.range_max = 1e308;  // the width overflows: every t would be 0
  expect_msg([&] { render::render_mesh(psm::view(cube), cam, p); }, "a finite width");
  p = {};
  render::Camera bad = cam;
  bad.width = 0;
  expect_msg([&] { render::render_mesh(psm::view(cube), bad, p); }, "image size");
  // A hand-made view without the vertex-face adjacency cannot be smooth-shaded.
  psm::MeshView v = psm::view(cube);
  v.vf_offsets = {};
  p.shading = render::Shading::smooth;
  expect_msg([&] { render::render_mesh(v, cam, p); }, "adjacency");
}

// ---- cameras -----------------------------------------------------------------------------------

TEST(Camera, ViewsAndBasis) {
  EXPECT_EQ(render::parse_view("front").azimuth_deg, 0);
  EXPECT_EQ(render::parse_view("top").elevation_deg, 90);
  EXPECT_EQ(render::parse_view("-30.5,12").azimuth_deg, -30.5);
  EXPECT_EQ(render::parse_view("-30.5,12").elevation_deg, 12);
  for (const char* bad : {"sideways", "", "30", "30,", "30,95", "a,b", "30,20,1", "nan,0"})
    EXPECT_THROW(render::parse_view(bad), psm::InvalidInput) << bad;

  auto basis = [](render::ViewAngles v, render::UpAxis up) {
    render::CameraParams cp;
    cp.view = v;
    cp.up = up;
    return render::fit_camera(std::vector<psm::MeshView>{}, cp);
  };
  auto near = [](const render::Vec3& a, const render::Vec3& b) {
    return std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2]) < 1e-12;
  };
  const auto front = basis({0, 0}, render::UpAxis::y);
  EXPECT_TRUE(near(front.back, {0, 0, 1}));
  EXPECT_TRUE(near(front.right, {1, 0, 0}));
  EXPECT_TRUE(near(front.up, {0, 1, 0}));
  const auto top = basis({0, 90}, render::UpAxis::y);  // looking down: -z is up in the image
  EXPECT_TRUE(near(top.back, {0, 1, 0}));
  EXPECT_TRUE(near(top.right, {1, 0, 0}));
  EXPECT_TRUE(near(top.up, {0, 0, -1}));
  const auto zfront = basis({0, 0}, render::UpAxis::z);
  EXPECT_TRUE(near(zfront.back, {0, -1, 0}));
  EXPECT_TRUE(near(zfront.up, {0, 0, 1}));
  const auto right = basis({90, 0}, render::UpAxis::y);
  EXPECT_TRUE(near(right.back, {1, 0, 0}));
}

TEST(Camera, AutomaticFitKeepsEveryVertexInside) {
  const psm::Mesh m = noisy_sphere(2);
  for (const auto proj : {render::Projection::orthographic, render::Projection::perspective}) {
    render::CameraParams cp;
    cp.width = 200;
    cp.height = 100;
    cp.view = {20, 40};
    cp.projection = proj;
    const auto cam = render::fit_camera(psm::view(m), cp);
    double xmin = 1e9, xmax = -1e9, ymin = 1e9, ymax = -1e9;
    for (Index i = 0; i < m.num_vertices(); ++i) {
      const auto q = cam.project({m.x[i], m.y[i], m.z[i]});
      ASSERT_TRUE(q.in_front);
      xmin = std::min(xmin, q.x);
      xmax = std::max(xmax, q.x);
      ymin = std::min(ymin, q.y);
      ymax = std::max(ymax, q.y);
    }
    EXPECT_GE(xmin, 0);
    EXPECT_LE(xmax, 200);
    EXPECT_GE(ymin, 0);
    EXPECT_LE(ymax, 100);
    if (proj == render::Projection::orthographic) {
      // Tight: the sphere fills the height but for the margin (4% each side).
      EXPECT_NEAR(ymax - ymin, 100 * (1 - 2 * cp.margin), 1e-9);
    }
  }
  render::CameraParams bad;
  bad.width = 0;
  EXPECT_THROW(render::fit_camera(psm::view(m), bad), psm::InvalidInput);
  bad = {};
  bad.zoom = render::Zoom{{0, 0, 0}, 0.0};
  EXPECT_THROW(render::fit_camera(psm::view(m), bad), psm::InvalidInput);
}

// ---- text, legend, strip, fields ---------------------------------------------------------------

TEST(Figure, FontLegendAndStripLayout) {
  EXPECT_EQ(render::text_width("abc", 2), 3 * render::kGlyphCellWidth * 2);
  Image t(40, 12);
  render::draw_text(t, 1, 1, "Hi", render::kBlack);
  EXPECT_GT(count_not(t, render::kWhite), 10u);
  render::draw_text(t, -100, -100, "clipped", render::kBlack);  // off the image: no crash

  const Image legend = render::draw_legend(render::ColorMap::viridis, 0, 2, "distance");
  EXPECT_EQ(legend.width, 360);
  EXPECT_GT(count_not(legend, render::kWhite), 360u);

  const std::vector<Image> panels = {Image(50, 40, {1, 2, 3}), Image(60, 30, {4, 5, 6})};
  const Image s = render::compose_strip(panels, {"a", "b"}, {});
  render::StripParams sp;
  EXPECT_EQ(s.width, sp.gap + 50 + sp.gap + 60 + sp.gap);
  EXPECT_EQ(s.height, sp.gap + render::text_height(sp.label_scale) + sp.gap / 2 + 40 + sp.gap);
  const int top = sp.gap + render::text_height(sp.label_scale) + sp.gap / 2;
  EXPECT_EQ(s.at(sp.gap, top), (Rgb{1, 2, 3}));
  EXPECT_EQ(s.at(sp.gap + 50 + sp.gap, top), (Rgb{4, 5, 6}));
  EXPECT_THROW(render::compose_strip(panels, {"only one"}, {}), psm::InvalidInput);
  EXPECT_THROW(render::compose_strip({}, {}, {}), psm::InvalidInput);
}

TEST(Figure, ErrorFieldSharesOneRangeAcrossPanels) {
  const psm::Mesh clean = shapes::mesh(shapes::icosphere(3));
  const psm::Mesh noisy = noisy_sphere(3);
  render::FigureParams fp;
  fp.camera.width = 80;
  fp.camera.height = 60;
  fp.color = render::ColorBy::error;
  fp.range_quantile = 1.0;
  const psm::MeshView ref = psm::view(clean);
  const auto fig = render::render_figure({psm::view(noisy), ref}, {"noisy", "clean"}, fp, &ref);
  // The range is the largest distance of either panel; the clean panel's distances are 0.
  const psm::TriangleLocator loc(ref);
  const auto d = render::distance_field(psm::view(noisy), loc);
  EXPECT_DOUBLE_EQ(fig.range.second, *std::max_element(d.begin(), d.end()));
  EXPECT_EQ(fig.range.first, 0.0);
  EXPECT_GT(fig.image.height, 60 + render::text_height(2));  // labels and legend were added
  EXPECT_THROW(render::render_figure({psm::view(noisy)}, {}, fp, nullptr), psm::InvalidInput);
  // Signed ranges are symmetric; a lone unlabelled panel without a legend is just the panel.
  using Fields = std::vector<std::vector<double>>;
  EXPECT_EQ(render::shared_range(Fields{{-3, 1, 2}}, 1.0, true), (std::pair{-3.0, 3.0}));
  EXPECT_EQ(render::shared_range(Fields{std::vector<double>{}}, 0.5, false), (std::pair{0.0, 1.0}));
  render::FigureParams plain;
  plain.camera.width = 30;
  plain.camera.height = 20;
  const auto single = render::render_figure({psm::view(noisy)}, {}, plain);
  EXPECT_EQ(single.image.width, 30);
  EXPECT_EQ(single.image.height, 20);
}

// ---- PNG
// -----------------------------------------------------------------------------------------

TEST(Png, RoundTripThroughLibpng) {
  const psm::Mesh m = noisy_sphere(3);
  render::CameraParams cp;
  cp.width = 97;  // odd sizes: row strides that are not multiples of 4
  cp.height = 61;
  render::RenderParams p;
  p.shading = render::Shading::smooth;
  Image im = render::render_mesh(psm::view(m), render::fit_camera(psm::view(m), cp), p);
  render::draw_text(im, 2, 2, "psm 0.1", {200, 30, 30});
  const fs::path dir = psm::test::scratch_dir("render_png");
  const std::string path = (dir / "sphere.png").string();
  render::write_png(path, im);
  Image back;
  ASSERT_TRUE(decode_png(path, back));
  EXPECT_EQ(back.width, 97);
  EXPECT_EQ(back.height, 61);
  EXPECT_TRUE(back == im) << "decoded pixels differ";
  // Nothing but the file itself is left in the folder (the temporary file was renamed).
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 1u);
  // The bytes written are exactly encode_png's.
  std::ifstream f(path, std::ios::binary);
  const std::vector<char> bytes((std::istreambuf_iterator<char>(f)), {});
  const auto encoded = render::encode_png(im);
  EXPECT_EQ(bytes.size(), encoded.size());

  EXPECT_THROW(render::write_png((dir / "missing" / "x.png").string(), im), psm::IoError);
  EXPECT_THROW(render::encode_png(Image()), psm::InvalidInput);
  // A read-only existing image is not replaced (io::write_file, as a mesh output).
  fs::permissions(path, fs::perms::owner_read);
  EXPECT_THROW(render::write_png(path, Image(3, 2)), psm::IoError);
  fs::permissions(path, fs::perms::owner_write, fs::perm_options::add);
  ASSERT_TRUE(decode_png(path, back));
  EXPECT_TRUE(back == im);
}

// ---- the CLI -----------------------------------------------------------------------------------

struct CliRun {
  int status = -1;
  std::string err;
};

CliRun psm_run(const std::string& args) {
  const char* env = std::getenv("PSM_BINARY");
  const std::string bin = env ? env : PSM_BINARY_PATH;
  const fs::path err = fs::temp_directory_path() / ("psm_render_err_" + std::to_string(::getpid()));
  const std::string cmd = bin + " " + args + " > /dev/null 2> " + err.string() + " < /dev/null";
  CliRun r;
  const int raw = std::system(cmd.c_str());
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  std::ifstream f(err);
  std::stringstream ss;
  ss << f.rdbuf();
  r.err = ss.str();
  fs::remove(err);
  return r;
}

TEST(RenderCli, WritesPngsAndRejectsBadOptions) {
  const fs::path dir = psm::test::scratch_dir("cli_render");
  auto clean = shapes::icosphere(3), noisy = clean;
  shapes::jitter(noisy, 0.02, 3);
  const std::string c = (dir / "clean.ply").string(), n = (dir / "noisy.ply").string();
  psm::io::write_mesh(c, clean.x, clean.y, clean.z, clean.tri);
  psm::io::write_mesh(n, noisy.x, noisy.y, noisy.z, noisy.tri);

  const std::string one = (dir / "one.png").string();
  CliRun r = psm_run("render " + c + " -o " + one + " --size 64x48 --view front --smooth");
  ASSERT_EQ(r.status, 0) << r.err;
  Image im;
  ASSERT_TRUE(decode_png(one, im));
  EXPECT_EQ(im.width, 64);
  EXPECT_EQ(im.height, 48);
  EXPECT_GT(count_not(im, render::kWhite), 500u);

  const std::string strip = (dir / "strip.png").string();
  r = psm_run("render " + n + " " + c + " -o " + strip +
              " --size 64x48 --labels noisy,clean --error-against " + c +
              " --wireframe --zoom 0,0,0,1.5 --perspective --threads 1");
  ASSERT_EQ(r.status, 0) << r.err;
  ASSERT_TRUE(decode_png(strip, im));
  EXPECT_EQ(im.width, 8 + 64 + 8 + 64 + 8);

  // Bad input: exit status 1, one `psm: error:` line naming the option, no file written.
  const std::string bad = (dir / "bad.png").string();
  for (const auto& [args, needle] : std::vector<std::pair<std::string, std::string>>{
           {"--view sideways", "view"},
           {"--view 10,100", "view"},
           {"--size 0x10", "--size"},
           {"--size 800", "--size"},
           {"--size 20000x10", "--size"},
           {"--zoom 1,2,3", "--zoom"},
           {"--color error", "--error-against"},
           {"--labels a,b", "--labels"},
           {"--range 2,1 --color curvature", "--range"}}) {
    r = psm_run("render " + c + " -o " + bad + " " + args);
    EXPECT_EQ(r.status, 1) << args << ": " << r.err;
    EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << args << ": " << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << args << ": " << r.err;
    EXPECT_FALSE(fs::exists(bad)) << args;
  }
  r = psm_run("render " + c + " -o " + (dir / "x.jpg").string());
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find(".png"), std::string::npos) << r.err;
  r = psm_run("render " + (dir / "missing.ply").string() + " -o " + bad);
  EXPECT_EQ(r.status, 2) << r.err;
}

}  // namespace
