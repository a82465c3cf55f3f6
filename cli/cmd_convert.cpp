// psm convert INPUT -o OUTPUT: re-encode a mesh (format from the extension), attributes kept.
#include "cli/common.hpp"

#include <iostream>
#include <memory>

namespace psm::cli {

void add_convert(CLI::App& app) {
  struct Opts {
    std::string input, output;
    bool ascii = false, overwrite = false;
  };
  auto o = std::make_shared<Opts>();
  CLI::App* sub = app.add_subcommand("convert", "Convert between PLY, OBJ, OFF and STL");
  sub->add_option("INPUT", o->input, "Mesh file to read")->required();
  sub->add_option("-o,--output", o->output, "Mesh file to write (format from its extension)")
      ->required();
  sub->add_flag("--ascii", o->ascii, "Write ASCII PLY instead of binary little-endian");
  sub->add_flag("--overwrite-input", o->overwrite, "Allow OUTPUT to be the INPUT file");
  sub->callback([o] {
    check_output_path(o->input, o->output, o->overwrite);
    Loaded l = load(o->input);  // validated: a bad mesh is never written out
    restore_nonfinite(l, l.mesh.x, l.mesh.y, l.mesh.z);  // written as read
    warn_output_format(l, o->output, o->ascii);
    io::WriteOptions w;
    w.obj_texture = &l.data.obj_texture;  // a textured OBJ keeps its mapping
    w.ply_comments = &l.data.ply_comments;  // and a PLY its header comments
    w.polygons = &l.data.polygons;  // and quads and polygons stay what they were
    w.ply_ascii = o->ascii;
    io::write_mesh(o->output, l.mesh.x, l.mesh.y, l.mesh.z, l.mesh.triangles,
                   l.data.vertex_attributes, w);
    const std::size_t nt = l.mesh.num_faces();
    // STL has no vertex list (three corners a triangle, which readers weld by position).
    if (io::format_from_path(o->output) == io::Format::stl) {
      std::cerr << "psm: wrote " << o->output << " (" << nt << " triangles)\n";
      return;
    }
    const std::size_t faces = l.data.polygons.faces(nt);
    std::cerr << "psm: wrote " << o->output << " (" << l.mesh.num_vertices() << " vertices, "
              << faces << " faces" << (faces != nt ? ", " + std::to_string(nt) + " triangles" : "")
              << ")\n";
  });
}

}  // namespace psm::cli
