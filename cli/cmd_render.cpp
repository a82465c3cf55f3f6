// psm render MESH... -o IMAGE.png: software-rendered pictures of meshes; several meshes make a
// labelled side-by-side strip seen by one camera, optionally coloured by curvature or by the
// distance to a clean reference.
#include "cli/common.hpp"
#include "render/figure.hpp"
#include "render/png.hpp"

#include <tbb/global_control.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

namespace psm::cli {
namespace {

struct Opts {
  std::vector<std::string> inputs, labels;
  std::string output, view = "iso", up = "y", size = "800x600", color = "none", fit = "all";
  std::string error_against, range, zoom;
  bool flat = false, smooth = false, wireframe = false, perspective = false, no_legend = false;
  bool json = false;
  double fov = 30;
  int supersample = 2, threads = 0;
};

// Comma-separated finite numbers, exactly `count` of them.
std::vector<double> numbers(const std::string& option, const std::string& text, std::size_t count,
                            const std::string& form) {
  std::vector<double> out;
  const char* p = text.data();
  const char* end = p + text.size();
  while (p <= end) {
    const char* comma = std::find(p, end, ',');
    double v = 0;
    auto r = std::from_chars(p, comma, v);
    if (r.ec != std::errc() || r.ptr != comma || !std::isfinite(v)) {
      out.clear();
      break;
    }
    out.push_back(v);
    if (comma == end) break;
    p = comma + 1;
  }
  if (out.size() != count)
    throw InvalidInput(option + ": expected " + form + ", got \"" + text + "\"");
  return out;
}

// "WxH" with both sides in [1, kMaxImageSide].
std::pair<int, int> parse_size(const std::string& text) {
  const std::string msg = "--size: expected WxH with 1.." + std::to_string(render::kMaxImageSide) +
                          " pixels per side (e.g. 800x600), got \"" + text + "\"";
  const std::size_t x = text.find_first_of("xX");
  if (x == std::string::npos) throw InvalidInput(msg);
  int w = 0, h = 0;
  auto r1 = std::from_chars(text.data(), text.data() + x, w);
  auto r2 = std::from_chars(text.data() + x + 1, text.data() + text.size(), h);
  if (r1.ec != std::errc() || r1.ptr != text.data() + x || r2.ec != std::errc() ||
      r2.ptr != text.data() + text.size() || w < 1 || h < 1 || w > render::kMaxImageSide ||
      h > render::kMaxImageSide)
    throw InvalidInput(msg);
  return {w, h};
}

bool has_png_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char ch) { return char(std::tolower(ch)); });
  return ext == ".png";
}

void run(const Opts& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!has_png_extension(o.output))
    throw InvalidInput(o.output + ": expected an output file name ending in .png");
  io::check_writable(o.output, false);  // before reading and rendering

  render::FigureParams fp;
  const auto [w, h] = parse_size(o.size);
  fp.camera.width = w;
  fp.camera.height = h;
  fp.camera.view = render::parse_view(o.view);
  fp.camera.up = o.up == "x"   ? render::UpAxis::x
                 : o.up == "z" ? render::UpAxis::z
                               : render::UpAxis::y;
  fp.camera.projection =
      o.perspective ? render::Projection::perspective : render::Projection::orthographic;
  fp.camera.fov_deg = o.fov;
  if (!o.zoom.empty()) {
    const auto z = numbers("--zoom", o.zoom, 4, "CX,CY,CZ,WIDTH in model units");
    if (!(z[3] > 0)) throw InvalidInput("--zoom: WIDTH must be > 0, got " + std::to_string(z[3]));
    fp.camera.zoom = render::Zoom{{z[0], z[1], z[2]}, z[3]};
  }
  fp.render.shading = o.smooth ? render::Shading::smooth : render::Shading::flat;
  fp.render.wireframe = o.wireframe;
  fp.render.supersample = o.supersample;
  fp.fit = o.fit == "first" ? render::FitTo::first : render::FitTo::all;
  fp.show_legend = !o.no_legend;

  std::string color = o.color;
  if (!o.error_against.empty() && color == "none") color = "error";
  if (color == "error" && o.error_against.empty())
    throw InvalidInput("--color error needs --error-against REFERENCE (a clean mesh)");
  if (color != "error" && !o.error_against.empty())
    throw InvalidInput("--error-against goes with --color error, not --color " + color);
  fp.color = color == "error"       ? render::ColorBy::error
             : color == "curvature" ? render::ColorBy::curvature
                                    : render::ColorBy::none;
  if (!o.range.empty()) {
    const auto r = numbers("--range", o.range, 2, "LO,HI with LO < HI");
    if (!(r[0] < r[1]) || !std::isfinite(r[1] - r[0]))
      throw InvalidInput("--range: expected LO < HI with a finite width HI - LO, got \"" +
                         o.range + "\"");
    fp.range = std::pair{r[0], r[1]};
  }

  std::vector<std::string> labels = o.labels;
  if (!labels.empty() && labels.size() != o.inputs.size())
    throw InvalidInput("--labels: " + std::to_string(labels.size()) + " labels for " +
                       std::to_string(o.inputs.size()) + " meshes");
  if (labels.empty() && o.inputs.size() > 1)
    for (const std::string& in : o.inputs)
      labels.push_back(std::filesystem::path(in).stem().string());

  std::optional<tbb::global_control> limit;
  limit_threads(o.threads, limit);

  std::vector<Loaded> loaded;
  loaded.reserve(o.inputs.size());
  for (const std::string& in : o.inputs) loaded.push_back(load(in));
  std::optional<Loaded> reference;
  if (!o.error_against.empty()) {
    reference.emplace(load(o.error_against));
    if (reference->mesh.num_faces() == 0)
      throw InvalidInput(o.error_against + ": the reference has no faces");
  }
  std::vector<MeshView> views;
  for (const Loaded& l : loaded) views.push_back(view(l.mesh));
  const MeshView ref_view = reference ? view(reference->mesh) : MeshView{};

  const render::Figure fig =
      render::render_figure(views, labels, fp, reference ? &ref_view : nullptr);
  render::write_png(o.output, fig.image);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  if (o.json) {
    nlohmann::json panels = nlohmann::json::array();
    for (std::size_t k = 0; k < fig.stats.size(); ++k)
      panels.push_back({{"input", o.inputs[k]},
                        {"label", labels.empty() ? "" : labels[k]},
                        {"covered_pixels", fig.stats[k].covered_pixels},
                        {"skipped_faces", fig.stats[k].skipped_faces}});
    nlohmann::json j = {{"output", o.output},         {"width", fig.image.width},
                        {"height", fig.image.height}, {"color", color},
                        {"panels", panels},           {"seconds", seconds}};
    if (fp.color != render::ColorBy::none) j["range"] = {fig.range.first, fig.range.second};
    std::cout << json_text(j) << "\n";
  } else {
    std::cerr << "psm: render: " << o.inputs.size() << " panel(s), " << fig.image.width << "x"
              << fig.image.height << " pixels in " << seconds << " s; wrote " << o.output << "\n";
  }
}

}  // namespace

void add_render(CLI::App& app) {
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand(
      "render", "Render meshes to a PNG (several meshes: a labelled strip, one camera)");
  sub->add_option("MESH", o->inputs, "Mesh files, one panel each, left to right")
      ->required()
      ->expected(1, -1);
  sub->add_option("-o,--output", o->output, "PNG file to write")->required();
  sub->add_option("--labels", o->labels,
                  "Comma-separated panel labels (default: file names "
                  "when there are several meshes)")
      ->delimiter(',');
  sub->add_option("--view", o->view,
                  "front, back, left, right, top, bottom, iso, or AZ,EL in "
                  "degrees (a negative AZ needs the = form: --view=-30,20)")
      ->capture_default_str();
  sub->add_option("--up", o->up, "World axis pointing up in the image")
      ->check(CLI::IsMember({"x", "y", "z"}))
      ->capture_default_str();
  sub->add_option("--size", o->size, "Size of each panel in pixels, WxH")->capture_default_str();
  auto* flat = sub->add_flag("--flat", o->flat, "Flat shading, one normal per face (default)");
  auto* smooth = sub->add_flag("--smooth", o->smooth, "Smooth shading (interpolated normals)");
  flat->excludes(smooth);
  sub->add_flag("--wireframe", o->wireframe, "Draw the triangle edges");
  sub->add_option("--color", o->color, "Colour by a per-vertex field")
      ->check(CLI::IsMember({"none", "curvature", "error"}))
      ->capture_default_str();
  sub->add_option("--error-against", o->error_against,
                  "Clean reference mesh: colour by each vertex's distance to it (implies "
                  "--color error; one range for all panels)");
  sub->add_option("--range", o->range,
                  "Colour range LO,HI in field units (default: 0 to the "
                  "99th percentile of all panels; curvature: symmetric)");
  sub->add_option("--zoom", o->zoom, "Crop: image centred on CX,CY,CZ and WIDTH model units wide");
  sub->add_option("--fit", o->fit, "Fit the camera to all meshes or to the first")
      ->check(CLI::IsMember({"all", "first"}))
      ->capture_default_str();
  sub->add_flag("--perspective", o->perspective, "Perspective instead of orthographic projection");
  sub->add_option("--fov", o->fov, "Perspective: vertical field of view in degrees")
      ->check(CLI::Range(1.0, 160.0))
      ->capture_default_str();
  sub->add_option("--supersample", o->supersample, "Samples per pixel along each axis (1..4)")
      ->check(CLI::Range(1, 4))
      ->capture_default_str();
  sub->add_flag("--no-legend", o->no_legend, "No colour legend under the panels");
  sub->add_option("--threads", o->threads, "Worker threads, 1 or more; more than the cores run "
                                           "as many as the cores (default: all cores)")
      ->check(CLI::Range(1, 1 << 20));
  sub->add_flag("--json", o->json, "Print one JSON object on stdout");
  sub->callback([o, sub] {
    // Options this render does not read: a warning each (its picture would otherwise silently
    // differ from what the command line seems to ask for).
    if (sub->count("--fov") && !o->perspective)
      std::cerr << "psm: warning: --fov is read only with --perspective; ignored\n";
    if (sub->count("--range") && o->color == "none" && o->error_against.empty())
      std::cerr << "psm: warning: --range is read only with --color or --error-against; "
                   "ignored\n";
    run(*o);
  });
}

}  // namespace psm::cli
