// psm noise INPUT -o OUTPUT --sigma LEVEL: seeded Gaussian noise in mean edge lengths (SPEC 3).
#include "cli/common.hpp"
#include "engine/noise.hpp"

#include <iostream>
#include <memory>

namespace psm::cli {

void add_noise(CLI::App& app) {
  struct Opts {
    std::string input, output, direction = "normal", boundary = "free";
    double level = 0.1;
    std::optional<double> sigma_abs;
    std::uint64_t seed = 1;
    bool json = false, ascii = false, overwrite = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("noise", "Add seeded Gaussian noise (sigma in mean edges)");
  sub->add_option("INPUT", o->input, "Clean mesh file")->required();
  sub->add_option("-o,--output", o->output, "Noisy mesh file to write")->required();
  auto* rel = sub->add_option("--sigma", o->level, "Standard deviation in mean edge lengths of INPUT")
      ->check(kNonNegative)
      ->capture_default_str();
  sub->add_option("--sigma-abs", o->sigma_abs, "Absolute standard deviation (mesh units)")
      ->check(kPositive)
      ->excludes(rel);
  sub->add_option("--direction", o->direction, "Along the vertex normal, a random direction, "
                                               "or independently per coordinate")
      ->check(CLI::IsMember({"normal", "random", "isotropic"}))
      ->capture_default_str();
  sub->add_option("--seed", o->seed, "Seed; the noise at vertex i depends only on (seed, i)")
      ->check(kUnsigned64)
      ->capture_default_str();
  sub->add_option("--boundary", o->boundary,
                  "Boundary and non-manifold vertices get noise (free, default) or keep their "
                  "positions (fixed: as psm smooth keeps them by default)")
      ->check(CLI::IsMember({"fixed", "free"}))
      ->capture_default_str();
  sub->add_flag("--json", o->json, "Print one JSON object on stdout");
  sub->add_flag("--ascii", o->ascii, "Write ASCII PLY instead of binary little-endian");
  sub->add_flag("--overwrite-input", o->overwrite, "Allow OUTPUT to be the INPUT file");
  sub->callback([o] {
    check_output_path(o->input, o->output, o->overwrite);
    Loaded l = load(o->input);
    warn_output_format(l, o->output, o->ascii);
    NoiseParams p;
    p.level = o->level;
    if (o->sigma_abs) p.sigma = *o->sigma_abs;
    p.direction = o->direction == "random"      ? NoiseDirection::random
                  : o->direction == "isotropic" ? NoiseDirection::isotropic
                                                : NoiseDirection::normal;
    p.seed = o->seed;
    p.keep_boundary = o->boundary == "fixed";
    const Index n = l.mesh.num_vertices();
    std::vector<Real> ox(n), oy(n), oz(n);
    NoiseStats s;
    // Noise drawn once per seam position (engine/seams.hpp: its copies move together, so the
    // seam stays closed), along the normals of a consistent winding.
    const Seams seams = find_seams(l, o->input, true, true, true);
    std::optional<Mesh> wound;
    wind(view(seams.mesh(l)), o->input, wound, false);
    naming_the_file(o->input,
                    [&] { s = add_noise(view(wound ? *wound : seams.mesh(l)), p, ox, oy, oz); });
    seams.follow(ox, oy, oz);
    if (seams.welded) {  // the welded mesh left every copy unchanged: now as its partner is
      s.unchanged -= seams.copies;
      for (Index i = 0; i < n; ++i) {
        const Index r = seams.rep[i];
        s.unchanged +=
            r != i && ox[r] == l.mesh.x[r] && oy[r] == l.mesh.y[r] && oz[r] == l.mesh.z[r];
      }
    }
    io::WriteOptions w;
    w.obj_texture = &l.data.obj_texture;  // a textured OBJ keeps its mapping
    w.ply_comments = &l.data.ply_comments;  // and a PLY its header comments
    w.polygons = &l.data.polygons;  // and quads and polygons stay what they were
    w.ply_ascii = o->ascii;
    refresh_normals(l, o->input, view(seams.mesh(l)), ox, oy, oz);
    seams.follow_normals(l.data.vertex_attributes);
    restore_nonfinite(l, ox, oy, oz);
    io::write_mesh(o->output, ox, oy, oz, l.mesh.triangles, l.data.vertex_attributes, w);
    if (o->json)
      std::cout << json_text({{"vertices", n}, {"sigma", s.sigma}, {"mean_edge", s.mean_edge},
                              {"direction", o->direction}, {"seed", o->seed},
                              {"boundary", o->boundary}, {"unchanged", s.unchanged}})
                << "\n";
    else
      std::cerr << "psm: noise sigma " << s.sigma << " ("
                << (s.mean_edge > 0 ? s.sigma / s.mean_edge : o->level) << " mean edges) on " << n
                << " vertices; wrote " << o->output << "\n";
  });
}

}  // namespace psm::cli
