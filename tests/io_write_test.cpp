// Atomic output: a failed write throws IoError naming the path and the system's reason, leaves
// no temporary file behind and leaves an existing output exactly as it was.
#include "io/detail/file_io.hpp"
#include "io_test_helpers.hpp"
#include "test_support.hpp"

#include <gmock/gmock.h>

#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <thread>

namespace psm::test {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::HasSubstr;

std::vector<std::string> files_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

void write(const std::string& path, const shapes::Soup& s, const io::WriteOptions& opt = {}) {
  io::write_mesh(path, s.x, s.y, s.z, s.tri, {}, opt);
}

TEST(IoWrite, MissingFolderFailsCleanly) {
  const auto dir = scratch_dir("io_write_missing");
  const std::string path = (dir / "no" / "such" / "out.ply").string();
  const std::string msg = io_error_of([&] { write(path, shapes::icosphere(1)); });
  EXPECT_THAT(msg, HasSubstr(path + ": the folder " + (dir / "no" / "such").string() +
                             " does not exist"));
  EXPECT_TRUE(files_in(dir).empty());
}

// A FIFO, a device or a socket at the output path (or at the end of a link) is refused: the
// rename would put a regular file in its place (as root, through a link, even /dev/null's).
TEST(IoWrite, AFifoIsNotReplaced) {
  const auto dir = scratch_dir("io_write_fifo");
  const std::string fifo = (dir / "pipe.ply").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0644), 0);
  fs::create_symlink("pipe.ply", dir / "link.ply");
  for (const std::string& path : {fifo, (dir / "link.ply").string()}) {
    EXPECT_THAT(io_error_of([&] { write(path, shapes::cube(2)); }),
                HasSubstr(path + ": exists and is not a regular file (a FIFO, device or socket)"));
    EXPECT_THAT(io_error_of([&] { io::check_writable(path); }), HasSubstr("not a regular file"));
  }
  EXPECT_TRUE(fs::is_fifo(fifo));
  EXPECT_EQ(files_in(dir), (std::vector<std::string>{"link.ply", "pipe.ply"}));
}

// A name near the folder's limit of 255 bytes still takes a temporary file beside it.
TEST(IoWrite, ALongFileNameIsWritable) {
  const auto dir = scratch_dir("io_write_long");
  const std::string name = std::string(251, 'a') + ".ply";
  write((dir / name).string(), shapes::cube(2));
  EXPECT_EQ(files_in(dir), std::vector<std::string>{name});
  EXPECT_GT(fs::file_size(dir / name), 100u);
  // One past the limit: refused up front (by check_writable too), not at the rename.
  const std::string too_long = (dir / (std::string(252, 'b') + ".ply")).string();
  EXPECT_THAT(io_error_of([&] { io::check_writable(too_long); }),
              HasSubstr("the file name has 256 bytes, more than the folder allows (255)"));
  EXPECT_EQ(files_in(dir), std::vector<std::string>{name});
}

// check_writable finds what would make the write fail, before the work, and touches nothing.
TEST(IoWrite, CheckWritableTouchesNothing) {
  const auto dir = scratch_dir("io_write_check");
  const std::string fresh = (dir / "new.ply").string(), kept = (dir / "kept.obj").string();
  spit(kept, "precious");
  io::check_writable(fresh);
  io::check_writable(kept);
  io::check_writable((dir / "image.png").string(), false);
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"kept.obj"});
  EXPECT_EQ(slurp(kept), "precious");
  EXPECT_THAT(io_error_of([&] { io::check_writable((dir / "image.png").string()); }),
              HasSubstr("unknown mesh format '.png'"));
  EXPECT_THAT(io_error_of([&] { io::check_writable((dir / "no" / "x.ply").string()); }),
              HasSubstr("does not exist"));
  EXPECT_THAT(io_error_of([&] { io::check_writable(dir.string() + "/", false); }),
              HasSubstr("not a file path"));
  // A folder given where a mesh file is expected is named as such (it has no extension).
  for (const std::string& folder : {dir.string(), dir.string() + "/"})
    EXPECT_THAT(io_error_of([&] { io::check_writable(folder); }),
                HasSubstr(folder + ": is a folder; expected a mesh file"));
  fs::permissions(kept, fs::perms::owner_read);
  EXPECT_THAT(io_error_of([&] { io::check_writable(kept); }), HasSubstr("read-only"));
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"kept.obj"});
}

TEST(IoWrite, ParentIsAFileFailsCleanly) {
  const auto dir = scratch_dir("io_write_notdir");
  spit((dir / "file").string(), "x");
  const std::string path = (dir / "file" / "out.obj").string();
  EXPECT_THAT(io_error_of([&] { write(path, shapes::icosphere(1)); }),
              HasSubstr("Not a directory"));
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"file"});
}

TEST(IoWrite, UnwritableFolderFailsCleanly) {
  if (::geteuid() == 0)
    GTEST_SKIP() << "running as root, which may write into a read-only folder; the missing-folder "
                    "and not-a-directory cases cover the open failure";
  const auto dir = scratch_dir("io_write_unwritable");
  spit((dir / "old.ply").string(), "old");
  fs::permissions(dir, fs::perms::owner_read | fs::perms::owner_exec);
  const std::string path = (dir / "old.ply").string();
  const std::string msg = io_error_of([&] { write(path, shapes::icosphere(1)); });
  fs::permissions(dir, fs::perms::owner_all);
  EXPECT_THAT(msg, HasSubstr(path + ": cannot create temporary file"));
  EXPECT_THAT(msg, HasSubstr("Permission denied"));
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"old.ply"});
  EXPECT_EQ(slurp(path), "old");
}

// The file-size limit makes write(2) fail with EFBIG partway through the output: the existing
// file must survive untouched and the temporary file must be gone.
TEST(IoWrite, FailureMidwayKeepsTheExistingOutput) {
  const auto dir = scratch_dir("io_write_midway");
  const std::string path = (dir / "mesh.ply").string();
  write(path, shapes::icosphere(1));
  const std::string before = slurp(path);
  const auto big = shapes::icosphere(5);  // ~400 kB binary: several buffer flushes

  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
  const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);  // get EFBIG instead of the signal
  rlimit small = old;
  small.rlim_cur = 300000;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  const std::string msg = io_error_of([&] { write(path, big); });
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &old), 0);
  std::signal(SIGXFSZ, old_handler);

  EXPECT_THAT(msg, HasSubstr(path + ": write failed: File too large"));
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"mesh.ply"});
  EXPECT_EQ(slurp(path), before);
  // And without the limit the same write succeeds and replaces the file.
  write(path, big);
  EXPECT_EQ(io::read_mesh(path).x.size(), big.x.size());
}

TEST(IoWrite, RenameFailureRemovesTheTemporaryFile) {
  const auto dir = scratch_dir("io_write_rename");
  const std::string path = (dir / "out.off").string();
  // A folder named as the output is refused up front; one that appears during the write makes
  // the rename fail (a non-empty folder cannot be replaced).
  io::detail::AtomicFileSink sink(path);
  sink.write("x", 1);
  fs::create_directories(dir / "out.off" / "inside");
  EXPECT_THAT(io_error_of([&] { sink.commit_file(); }), HasSubstr(path + ": cannot rename"));
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"out.off"});
  EXPECT_TRUE(fs::is_directory(dir / "out.off" / "inside"));
}

TEST(IoWrite, InvalidMeshWritesNothing) {
  const auto dir = scratch_dir("io_write_invalid");
  const std::string path = (dir / "mesh.stl").string();
  spit(path, "precious");
  auto s = shapes::icosphere(1);
  s.tri.back() = 999;
  EXPECT_THAT(io_error_of([&] { write(path, s); }), HasSubstr(path + ": triangle"));
  EXPECT_EQ(slurp(path), "precious");
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"mesh.stl"});
}

TEST(IoWrite, ReplacingKeepsPermissionsAndInputSurvives) {
  const auto dir = scratch_dir("io_write_replace");
  const std::string in = (dir / "in.ply").string(), out = (dir / "out.ply").string();
  write(in, shapes::torus(2, 1, 10, 6));
  const std::string input = slurp(in);
  spit(out, "old");
  fs::permissions(out, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  const io::MeshData m = io::read_mesh(in);
  io::write_mesh(out, m);
  EXPECT_EQ(slurp(out), input);  // same mesh, same writer: same bytes
  EXPECT_EQ(fs::status(out).permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  // In-place conversion (input == output) works: the input was fully read first.
  io::write_mesh(in, io::read_mesh(in), io::WriteOptions{true, {}});
  EXPECT_EQ(io::read_mesh(in).triangles, m.triangles);
  EXPECT_EQ(files_in(dir), (std::vector<std::string>{"in.ply", "out.ply"}));
}

TEST(IoWrite, ReadOnlyOutputIsNotReplaced) {
  // Only the folder's permission is needed to rename over a file; a file without write
  // permission is refused all the same (also for root, who passes access(W_OK)).
  const auto dir = scratch_dir("io_write_readonly");
  const std::string out = (dir / "out.ply").string();
  spit(out, "precious");
  fs::permissions(out, fs::perms::owner_read | fs::perms::group_read | fs::perms::others_read);
  EXPECT_THAT(io_error_of([&] { write(out, shapes::cube(2)); }),
              AllOf(HasSubstr(out), HasSubstr("read-only")));
  EXPECT_EQ(slurp(out), "precious");
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"out.ply"});
  fs::permissions(out, fs::perms::owner_write, fs::perm_options::add);
  write(out, shapes::cube(2));  // writable again: replaced
  EXPECT_NE(slurp(out), "precious");
}

// A symbolic link is written through: its target gets the new file, the link stays a link (a
// rename onto the link itself would replace it by a copy and leave the target stale). Relative
// links resolve from the link's folder; a dangling link creates its target.
TEST(IoWrite, SymbolicLinksAreWrittenThrough) {
  const auto dir = scratch_dir("io_write_symlink");
  fs::create_directories(dir / "results");
  const std::string target = (dir / "results" / "v1.ply").string();
  write(target, shapes::cube(2));
  const std::string old = slurp(target);
  fs::create_symlink("results/v1.ply", dir / "current.ply");  // relative to its folder
  fs::create_symlink("current.ply", dir / "again.ply");         // a link to a link
  const auto torus = shapes::torus(2, 1, 10, 6);
  write((dir / "again.ply").string(), torus);
  EXPECT_TRUE(fs::is_symlink(dir / "again.ply"));
  EXPECT_TRUE(fs::is_symlink(dir / "current.ply"));
  EXPECT_EQ(fs::read_symlink(dir / "current.ply"), fs::path("results/v1.ply"));
  EXPECT_NE(slurp(target), old);
  EXPECT_EQ(io::read_mesh(target).triangles, torus.tri);
  EXPECT_EQ(files_in(dir / "results"), std::vector<std::string>{"v1.ply"});  // no temporary left

  fs::create_symlink(dir / "results" / "v2.ply", dir / "next.ply");  // absolute, dangling
  write((dir / "next.ply").string(), torus);
  EXPECT_TRUE(fs::is_symlink(dir / "next.ply"));
  EXPECT_EQ(io::read_mesh((dir / "results" / "v2.ply").string()).triangles, torus.tri);

  // A link to a folder, or a folder itself, is refused before anything is written.
  fs::create_symlink("results", dir / "folder_link.ply");
  const std::byte one[1] = {std::byte(1)};
  for (const fs::path& f : {dir / "folder_link.ply", dir / "results"})
    EXPECT_THAT(io_error_of([&] { io::write_file(f.string(), one); }),
                AllOf(HasSubstr(f.string()), HasSubstr("names a folder")));
  EXPECT_EQ(files_in(dir / "results"), (std::vector<std::string>{"v1.ply", "v2.ply"}));

  fs::create_symlink("loop_b.ply", dir / "loop_a.ply");
  fs::create_symlink("loop_a.ply", dir / "loop_b.ply");
  const std::string loop = (dir / "loop_a.ply").string();
  EXPECT_THAT(io_error_of([&] { write(loop, torus); }),
              AllOf(HasSubstr(loop), HasSubstr("symbolic links")));
  EXPECT_TRUE(fs::is_symlink(dir / "loop_a.ply"));
}

// remove_partial_outputs() racing with writes on another thread (a signal handler may run on
// any thread): every write either lands whole or fails with IoError, no temporary file stays,
// and nothing else in the folder is touched.
TEST(IoWrite, CleanupRacingWithWritesOnAnotherThread) {
  const auto dir = scratch_dir("io_write_cleanup_race");
  const std::string keep = (dir / "keep.bin").string(), out = (dir / "out.bin").string();
  spit(keep, "keep");
  std::vector<std::byte> bytes(64 << 10);
  for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = std::byte(i * 7);
  std::atomic<bool> done{false};
  int landed = 0, failed = 0;
  std::thread writer([&] {
    for (int k = 0; k < 300; ++k) {
      try {
        io::write_file(out, bytes);
        ++landed;
      } catch (const IoError&) {
        ++failed;
      }
    }
    done = true;
  });
  while (!done) {  // paced, so that some writes land between two cleanups
    io::remove_partial_outputs();
    std::this_thread::sleep_for(std::chrono::microseconds(300));
  }
  writer.join();
  EXPECT_EQ(landed + failed, 300);
  EXPECT_GT(failed, 0);  // the cleanup did reach writes in progress
  EXPECT_EQ(slurp(keep), "keep");
  if (landed > 0) {
    EXPECT_EQ(slurp(out).size(), bytes.size());
  }
  std::printf("[ cleanup race ] %d writes landed, %d failed\n", landed, failed);
  const auto names = files_in(dir);
  for (const auto& n : names) EXPECT_TRUE(n == "keep.bin" || n == "out.bin") << n;
}

// As protected_symlinks: in a sticky world-writable folder (/tmp), a link owned by another user
// (and not by the folder's owner) is not followed, so it cannot aim a write at the user's
// files; the user's own links there are. Needs root (lchown to another user).
TEST(IoWrite, AnotherUsersLinkInAStickyFolderIsNotFollowed) {
  const auto dir = scratch_dir("io_write_sticky");
  fs::create_directories(dir / "private");
  fs::create_directories(dir / "shared");
  fs::permissions(dir / "shared", fs::perms::all | fs::perms::sticky_bit);
  const std::string victim = (dir / "private" / "precious.ply").string();
  spit(victim, "precious");
  const fs::path planted = dir / "shared" / "out.ply", own = dir / "shared" / "mine.ply";
  fs::create_symlink(victim, planted);
  fs::create_symlink(victim, own);
  if (::lchown(planted.c_str(), 12345, 12345) != 0)
    GTEST_SKIP() << "cannot give the link to another user (needs root)";
  EXPECT_THAT(io_error_of([&] { write(planted.string(), shapes::cube(2)); }),
              AllOf(HasSubstr(planted.string()), HasSubstr("not followed")));
  EXPECT_EQ(slurp(victim), "precious");
  EXPECT_TRUE(fs::is_symlink(planted));
  write(own.string(), shapes::cube(2));  // the user's own link: followed
  EXPECT_NE(slurp(victim), "precious");
  EXPECT_TRUE(fs::is_symlink(own));
}

TEST(IoWriteDeathTest, SignalDuringAWriteLeavesNoTemporaryFile) {
  // Stopped by SIGTERM (as by Ctrl-C or kill) in the middle of a write, with the handlers the
  // psm command installs: the temporary file is removed, the existing output stays as it was,
  // and the process still ends by the signal.
  const auto dir = scratch_dir("io_write_signal");
  const std::string path = (dir / "out.ply").string();
  spit(path, "precious");
  EXPECT_EXIT(
      {
        io::remove_partial_outputs_on_signals();
        io::detail::AtomicFileSink sink(path);
        sink.write("partial", 7);
        sink.flush();
        if (!fs::exists(sink.temp_path())) std::_Exit(3);  // the temporary file was written
        std::raise(SIGTERM);
        std::_Exit(4);  // not reached
      },
      ::testing::KilledBySignal(SIGTERM), "");
  EXPECT_EQ(files_in(dir), std::vector<std::string>{"out.ply"});
  EXPECT_EQ(slurp(path), "precious");
}

TEST(IoWrite, ReadingAFolderFails) {
  const auto dir = scratch_dir("io_read_folder");
  fs::create_directories(dir / "mesh.ply");
  EXPECT_THAT(io_error_of([&] { io::read_mesh((dir / "mesh.ply").string()); }),
              HasSubstr("is a directory"));
}

}  // namespace
}  // namespace psm::test
