// The committed fuzz regression corpus (fuzz/regressions/<target>/) and the generated seeds
// (fuzz/seeds.hpp) as a unit test in every build, sanitized or not and with any compiler: each
// input goes through the same checks as its libFuzzer target (fuzz/fuzz_checks.hpp), which
// abort on a violated property, so a crash that was found and fixed fails this test if it comes
// back, and so does one on a seed (small shapes in every format, degenerate smooth encodings).
#include "fuzz_checks.hpp"
#include "seeds.hpp"
#include "shapes.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

std::vector<std::uint8_t> slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

// Runs every file of fuzz/regressions/<target>; returns how many there were.
template <class Fn>
int replay(const std::string& target, Fn&& fn) {
  const fs::path dir = fs::path(PSM_FUZZ_REGRESSIONS) / target;
  int n = 0;
  if (!fs::is_directory(dir)) return 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file() || e.path().filename().string().starts_with(".")) continue;
    SCOPED_TRACE(e.path().string());
    const std::vector<std::uint8_t> bytes = slurp(e.path());
    fn(bytes.data(), bytes.size());
    ++n;
  }
  return n;
}

const std::pair<const char*, psm::io::Format> kReaders[] = {{"ply", psm::io::Format::ply_binary},
                                                            {"obj", psm::io::Format::obj},
                                                            {"off", psm::io::Format::off},
                                                            {"stl", psm::io::Format::stl}};

TEST(FuzzRegressions, Readers) {
  ASSERT_TRUE(fs::is_directory(PSM_FUZZ_REGRESSIONS)) << PSM_FUZZ_REGRESSIONS;
  int n = 0;
  for (const auto& [name, format] : kReaders)
    n += replay(name, [format = format](const std::uint8_t* d, std::size_t s) {
      psm::fuzz::reader_one_input(d, s, format);
    });
  std::printf("replayed %d reader regression input(s)\n", n);
  EXPECT_GE(n, 5);  // committed: 3 PLY, 2 OBJ
}

TEST(FuzzRegressions, Smooth) {
  const int n = replay("smooth", [](const std::uint8_t* d, std::size_t s) {
    psm::fuzz::smooth_one_input(d, s);
  });
  std::printf("replayed %d smooth regression input(s)\n", n);
  if (n == 0) GTEST_SKIP() << "no smooth regression input is committed (the seeds run in Seeds)";
}

TEST(FuzzRegressions, Seeds) {
  std::map<std::string, int> count;
  psm::fuzz::make_seeds([&](const std::string& target, const std::string& name,
                            const std::vector<std::uint8_t>& b) {
    SCOPED_TRACE(target + "/" + name);
    ++count[target];
    if (target == "smooth") return psm::fuzz::smooth_one_input(b.data(), b.size());
    for (const auto& [t, format] : kReaders)
      if (target == t) return psm::fuzz::reader_one_input(b.data(), b.size(), format);
    ADD_FAILURE() << "no such target";
  });
  for (const auto& [t, c] : count) std::printf("%s: %d seed(s)\n", t.c_str(), c);
  for (const char* t : {"ply", "obj", "off", "stl"}) EXPECT_GE(count[t], 11) << t;
  EXPECT_GE(count["smooth"], 11 * 8 + 2);  // each shape with 7 flags and tiny, 2 raw encodings
}

// The harness itself: a decoded seed round-trips, and its checks reject what they should.
TEST(FuzzRegressions, HarnessDecodesWhatItEncodes) {
  const auto s = psm::shapes::icosphere(1);
  const auto bytes = psm::fuzz::encode_mesh(s.x, s.y, s.z, s.tri, 0, 128 - 12);
  const psm::fuzz::FuzzMesh m = psm::fuzz::decode_mesh(bytes.data(), bytes.size());
  ASSERT_EQ(m.x.size(), s.x.size());
  EXPECT_EQ(m.tri, s.tri);
  for (std::size_t i = 0; i < s.x.size(); ++i) EXPECT_NEAR(m.x[i], s.x[i], 1.0 / 4096);
  psm::fuzz::smooth_one_input(bytes.data(), bytes.size());  // a valid mesh passes every check
  // Flag bit 6: the robust variant with its risk-based stop (bit 7: mollified curvature).
  for (const std::uint8_t fl : {std::uint8_t(64), std::uint8_t(64 | 128 | 4)}) {
    const auto rb = psm::fuzz::encode_mesh(s.x, s.y, s.z, s.tri, fl, 128 - 12);
    EXPECT_EQ(psm::fuzz::decode_mesh(rb.data(), rb.size()).psm.variant, psm::Variant::robust);
    psm::fuzz::smooth_one_input(rb.data(), rb.size());
  }
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH(
      {
        const psm::Mesh mesh = psm::shapes::mesh(psm::shapes::icosphere(1));
        std::vector<psm::Real> far(mesh.num_vertices(), 100.0f);
        psm::fuzz::check_in_ring_box(psm::view(mesh), far, far, far, "test");
      },
      "outside its ring's range");
}

}  // namespace
