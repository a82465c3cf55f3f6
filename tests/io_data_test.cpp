// The real meshes of ../shared/data load with the counts of its README, and every file in
// data/invalid gives a clear IoError (or, for the duplicate face, loads with a warning).
#include "io_test_helpers.hpp"
#include "test_support.hpp"

#include <gmock/gmock.h>

#include <filesystem>
#include <map>

namespace psm::test {
namespace {

using ::testing::HasSubstr;

TEST(IoData, RealMeshesHaveTheirReadmeCounts) {
  PSM_REQUIRE_DATA();
  const std::pair<const char*, std::pair<std::size_t, std::size_t>> meshes[] = {
      {"fandisk.ply", {6475, 12946}},    {"block.ply", {8771, 17550}},
      {"octa_flower.ply", {17641, 35278}}, {"bunny.ply", {34834, 69451}},
      {"bunny_small.ply", {3485, 6966}}, {"venus.ply", {711, 1418}},
      {"igea.ply", {134345, 268686}},    {"casting.ply", {9197, 18426}},
      {"trim_star.ply", {5192, 10384}}};
  for (const auto& [file, counts] : meshes) {
    SCOPED_TRACE(file);
    const io::MeshData m = io::read_mesh((data_dir() / file).string());
    EXPECT_EQ(m.x.size(), counts.first);
    EXPECT_EQ(m.triangles.size() / 3, counts.second);
    EXPECT_TRUE(valid_mesh(m));
    EXPECT_TRUE(m.warnings.empty()) << m.warnings.front();  // clean meshes, per the README
    EXPECT_TRUE(m.vertex_attributes.empty());
  }
}

TEST(IoData, RealMeshSurvivesEveryFormat) {
  PSM_REQUIRE_DATA();
  const io::MeshData m = io::read_mesh((data_dir() / "fandisk.ply").string());
  for (const auto f : {io::Format::ply_ascii, io::Format::obj, io::Format::off}) {
    const io::MeshData r =
        io::read_mesh_from_memory(io::write_mesh_to_memory(f, m), f, "fandisk copy");
    EXPECT_TRUE(same_bits(r.x, m.x));
    EXPECT_TRUE(same_bits(r.y, m.y));
    EXPECT_TRUE(same_bits(r.z, m.z));
    EXPECT_EQ(r.triangles, m.triangles);
  }
  const io::MeshData s = io::read_mesh_from_memory(
      io::write_mesh_to_memory(io::Format::stl, m), io::Format::stl, "fandisk.stl");
  EXPECT_EQ(s.x.size(), m.x.size());  // welding finds every vertex again
  EXPECT_EQ(s.triangles.size(), m.triangles.size());
}

TEST(IoData, EveryInvalidFileGivesAClearError) {
  PSM_REQUIRE_DATA();
  // File -> phrases its message must hold (besides the file name). Every file in the folder
  // must be listed, so a new one cannot go untested.
  const std::map<std::string, std::vector<std::string>> expected = {
      {"empty.obj", {"empty file (0 bytes)"}},
      {"empty.off", {"empty file (0 bytes)"}},
      {"empty.ply", {"empty file (0 bytes)"}},
      {"OutOfMemory.off", {"line 2", "declares 353535235358 vertices", "more than the limit"}},
      {"cube_binary_truncated.ply", {"12 'face' elements", "only 9 bytes follow", "truncated"}},
      // After the 0-vertex face (skipped), "2<CR>20": a line of 2 vertices, the first 20.
      {"invalid.off", {"line 7", "face 1 has vertex index 20; expected 0 to 3 - 1"}},
      {"malformed.obj", {"line 23", "vertex index 12 is out of range (8 vertices"}},
      {"points_only.ply", {"no 'face' element", "4 points", "point cloud"}},
  };
  std::size_t seen = 0;
  for (const auto& entry : std::filesystem::directory_iterator(data_dir() / "invalid")) {
    const std::string file = entry.path().filename().string();
    if (file == "README.md") continue;
    SCOPED_TRACE(file);
    ++seen;
    // These load; see the next tests.
    if (file == "venus_duplicate_face.obj" || file == "malformed2.obj") continue;
    const auto it = expected.find(file);
    ASSERT_NE(it, expected.end()) << "no expectation for invalid/" << file;
    const std::string path = entry.path().string();
    const std::string msg = io_error_of([&] { io::read_mesh(path); });
    EXPECT_THAT(msg, ::testing::StartsWith(path + ": "));
    for (const auto& phrase : it->second) EXPECT_THAT(msg, HasSubstr(phrase));
  }
  EXPECT_EQ(seen, expected.size() + 2);
}

// An empty "f" line, a usemtl of a material no file defines and an "o -1": the cube's five
// quads read (the empty face skipped, named by its line).
TEST(IoData, EmptyFaceLineLoadsWithAWarning) {
  PSM_REQUIRE_DATA();
  const io::MeshData m = io::read_mesh((data_dir() / "invalid" / "malformed2.obj").string());
  EXPECT_TRUE(valid_mesh(m));
  EXPECT_EQ(m.x.size(), 8u);
  EXPECT_EQ(m.triangles.size() / 3, 10u);
  ASSERT_EQ(m.warnings.size(), 1u);
  EXPECT_EQ(m.warnings[0], "skipped 1 face(s) of fewer than 3 vertices (points or lines; the "
                           "first: face 1 (0 vertices) at line 23)");
}

TEST(IoData, DuplicateFaceLoadsWithAWarning) {
  PSM_REQUIRE_DATA();
  const std::string path = (data_dir() / "invalid" / "venus_duplicate_face.obj").string();
  const io::MeshData m = io::read_mesh(path);  // its mtllib names a missing file: ignored
  EXPECT_TRUE(valid_mesh(m));
  EXPECT_EQ(m.x.size(), 711u);
  EXPECT_EQ(m.triangles.size() / 3, 1419u);  // venus.ply's 1418 plus the copy, kept
  ASSERT_EQ(m.warnings.size(), 1u);
  EXPECT_THAT(m.warnings[0], ::testing::StartsWith("1 face(s) repeat the vertices of an earlier"));
  // Lines "f 655 647 656" and "f 647 656 655" of the file: 0-based vertices 654 646 655.
  EXPECT_THAT(m.warnings[0],
              HasSubstr("triangle 1289 has the vertices of triangle 1258, 0-based: 654 646 655"));
}

}  // namespace
}  // namespace psm::test
