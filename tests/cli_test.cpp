// The psm program as a user runs it: exit statuses, `psm: error:` lines, JSON output, files.
#include "engine/shapes.hpp"
#include "io/mesh_io.hpp"
#include "test_support.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;

struct CliRun {
  int status = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Runs `psm ARGS` through the shell, capturing stdout and stderr.
CliRun psm_run(const std::string& args) {
  const char* bin = std::getenv("PSM_BINARY");
  EXPECT_NE(bin, nullptr) << "PSM_BINARY is set by ctest";
  const fs::path dir = fs::temp_directory_path();
  const std::string tag = std::to_string(::getpid());
  const fs::path out = dir / ("psm_cli_out_" + tag), err = dir / ("psm_cli_err_" + tag);
  const std::string cmd = std::string(bin ? bin : "psm") + " " + args + " > " + out.string() +
                          " 2> " + err.string() + " < /dev/null";
  CliRun r;
  const int raw = std::system(cmd.c_str());
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

void write_cube(const fs::path& p) {
  const auto s = psm::shapes::cube(3);
  psm::io::write_mesh(p.string(), s.x, s.y, s.z, s.tri);
}

TEST(Cli, HelpForEverySubcommand) {
  for (const char* sub : {"", "info", "convert", "demo", "smooth"}) {
    const CliRun r = psm_run(std::string(sub) + " --help");
    EXPECT_EQ(r.status, 0) << sub;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << sub;
  }
}

TEST(Cli, InfoJsonOnFandisk) {
  PSM_REQUIRE_DATA();
  const CliRun r = psm_run("info " + (psm::test::data_dir() / "fandisk.ply").string() + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["vertices"], 6475);
  EXPECT_EQ(j["faces"], 12946);
  EXPECT_EQ(j["boundary_edges"], 0);
  EXPECT_EQ(j["nonmanifold_edges"], 0);
  EXPECT_GT(j["mean_edge"].get<double>(), 0.0);
  EXPECT_GT(j["bbox_diagonal"].get<double>(), 0.0);
}

TEST(Cli, InfoOnGeneratedCube) {
  const fs::path dir = psm::test::scratch_dir("cli_info");
  write_cube(dir / "cube.off");
  const CliRun r = psm_run("info " + (dir / "cube.off").string() + " --json");
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["vertices"], 6 * 9 + 2);
  EXPECT_EQ(j["faces"], 12 * 9);
  EXPECT_EQ(j["components"], 1);
  EXPECT_NEAR(j["bbox_diagonal"].get<double>(), std::sqrt(3.0), 1e-6);
}

TEST(Cli, ErrorsAreOneLineWithStatus) {
  const fs::path dir = psm::test::scratch_dir("cli_err");
  CliRun r = psm_run("info " + (dir / "missing.ply").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("missing.ply"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());

  r = psm_run("info");  // missing argument
  EXPECT_EQ(r.status, 1);
  EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << r.err;

  r = psm_run("frobnicate");
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << r.err;

  std::ofstream(dir / "bad.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n";
  r = psm_run("info " + (dir / "bad.off").string());
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << r.err;
  EXPECT_NE(r.err.find("bad.off"), std::string::npos) << r.err;
}

TEST(Cli, InvalidFilesGiveClearErrors) {
  PSM_REQUIRE_DATA();
  for (const auto& e : fs::directory_iterator(psm::test::data_dir() / "invalid")) {
    const std::string name = e.path().filename().string();
    const CliRun r = psm_run("info " + e.path().string() + " --json");
    if (name == "venus_duplicate_face.obj") {
      EXPECT_EQ(r.status, 0) << r.err;
      EXPECT_NE(r.err.find("psm: warning: "), std::string::npos) << r.err;
      continue;
    }
    EXPECT_NE(r.status, 0) << name;
    EXPECT_EQ(r.err.rfind("psm: error: ", 0), 0u) << name << ": " << r.err;
    EXPECT_NE(r.err.find(name), std::string::npos) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
}

TEST(Cli, ConvertRoundTripAndProtectsInput) {
  const fs::path dir = psm::test::scratch_dir("cli_convert");
  write_cube(dir / "a.ply");
  CliRun r = psm_run("convert " + (dir / "a.ply").string() + " -o " + (dir / "b.obj").string());
  ASSERT_EQ(r.status, 0) << r.err;
  r = psm_run("convert " + (dir / "b.obj").string() + " -o " + (dir / "c.ply").string());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto a = psm::io::read_mesh((dir / "a.ply").string());
  const auto c = psm::io::read_mesh((dir / "c.ply").string());
  EXPECT_EQ(a.x, c.x);
  EXPECT_EQ(a.triangles, c.triangles);

  // Output == input is refused without the explicit flag; the file stays as it was.
  const std::string before = slurp(dir / "a.ply");
  r = psm_run("convert " + (dir / "a.ply").string() + " -o " + (dir / "a.ply").string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--overwrite-input"), std::string::npos) << r.err;
  EXPECT_EQ(slurp(dir / "a.ply"), before);
  r = psm_run("convert " + (dir / "a.ply").string() + " -o " + (dir / "a.ply").string() +
              " --overwrite-input --ascii");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(slurp(dir / "a.ply").rfind("ply\nformat ascii", 0), 0u);

  // A failed conversion leaves an existing output untouched and no temporary file behind.
  std::ofstream(dir / "bad.off") << "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 9\n";
  const std::string kept = slurp(dir / "b.obj");
  r = psm_run("convert " + (dir / "bad.off").string() + " -o " + (dir / "b.obj").string());
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(slurp(dir / "b.obj"), kept);
  for (const auto& e : fs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(Cli, DemoRuns) {
  const CliRun r = psm_run("demo");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_FALSE(r.out.empty());
}

}  // namespace
