// Input mapping and atomic output (POSIX): mmap of regular files, read() for the rest, and a
// buffered sink writing a temporary file beside the target, renamed into place on success.
#include "io/detail/file_io.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>

namespace psm::io::detail {
namespace {

std::string errno_text(int err) { return std::strerror(err); }

// The temporary files of the writes in progress, for remove_partial_outputs() (a signal
// handler's cleanup): fixed slots of lock-free atomics and plain char arrays, since a handler may
// only use async-signal-safe operations. State 0: free; 1: being filled; 2 + k: holds a path that
// k cleanups (handlers, possibly on other threads) are reading, so it may not be freed and
// refilled under them until k is 0.
constexpr int kTempSlots = 16;
struct TempSlot {
  std::atomic<int> state{0};
  char path[4096];
};
TempSlot temp_slots[kTempSlots];
static_assert(std::atomic<int>::is_always_lock_free);

int register_temp(const std::string& path) {
  if (path.size() >= sizeof(TempSlot::path)) return -1;  // not cleaned up by a signal
  for (int i = 0; i < kTempSlots; ++i) {
    int expected = 0;
    if (temp_slots[i].state.compare_exchange_strong(expected, 1)) {
      std::memcpy(temp_slots[i].path, path.c_str(), path.size() + 1);
      temp_slots[i].state.store(2);
      return i;
    }
  }
  return -1;  // more writes at once than slots: this one is not cleaned up by a signal
}

void unregister_temp(int slot) {
  if (slot < 0) return;
  // Waits out the cleanups reading the path (each is one unlink long).
  for (int expected = 2; !temp_slots[slot].state.compare_exchange_weak(expected, 0);) {
    if (expected < 2) return;  // not held (never happens: one release each)
    expected = 2;
  }
}

// The file a path names once its symbolic links are followed (the path itself if it is none),
// so that writing it replaces the link's target. A dangling link names the file to create.
// As Linux's protected_symlinks: a link in a sticky world-writable folder (/tmp) is followed
// only if the user or the folder's owner owns it, so that a link planted there by another user
// cannot aim the write (a rename in a folder of the victim's) at a file of the victim's.
std::string follow_links(const std::string& path) {
  namespace fs = std::filesystem;
  fs::path p(path);
  for (int hops = 0; hops <= 40; ++hops) {  // 40: Linux's own limit (ELOOP)
    struct stat link {};
    if (::lstat(p.c_str(), &link) != 0 || !S_ISLNK(link.st_mode)) return p.string();
    if (hops == 40) break;
    const fs::path parent = p.parent_path().empty() ? fs::path(".") : p.parent_path();
    struct stat dir {};
    if (::stat(parent.c_str(), &dir) == 0 && (dir.st_mode & S_ISVTX) && (dir.st_mode & S_IWOTH) &&
        link.st_uid != ::geteuid() && link.st_uid != dir.st_uid)
      throw IoError(path + ": a symbolic link of another user in a shared sticky folder (" +
                    parent.string() + "); not followed");
    std::error_code ec;
    const fs::path t = fs::read_symlink(p, ec);
    if (ec) throw IoError(path + ": cannot read the symbolic link: " + ec.message());
    p = t.is_absolute() ? t : p.parent_path() / t;
  }
  throw IoError(path + ": too many levels of symbolic links");
}

// Closes a descriptor when leaving scope (read errors throw).
struct FdGuard {
  int fd;
  ~FdGuard() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

InputFile::InputFile(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw IoError(path + ": cannot open: " + errno_text(errno));
  FdGuard guard{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw IoError(path + ": cannot stat: " + errno_text(errno));
  if (S_ISDIR(st.st_mode)) throw IoError(path + ": is a directory, expected a mesh file");
  if (S_ISREG(st.st_mode)) {
    size_ = std::size_t(st.st_size);
    if (size_ == 0) return;
    // MAP_POPULATE maps the cached pages up front instead of faulting them in one at a time.
    void* m = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
    if (m != MAP_FAILED) {
      map_ = m;
      data_ = static_cast<const std::byte*>(m);
      return;
    }
    // Some file systems cannot map; fall through to reading.
  }
  std::size_t used = 0;
  buffer_.resize(std::size_t(1) << 16);
  for (;;) {
    if (used == buffer_.size()) buffer_.resize(buffer_.size() * 2);
    const ssize_t got = ::read(fd, buffer_.data() + used, buffer_.size() - used);
    if (got < 0) {
      if (errno == EINTR) continue;
      throw IoError(path + ": read failed: " + errno_text(errno));
    }
    if (got == 0) break;
    used += std::size_t(got);
  }
  buffer_.resize(used);
  data_ = buffer_.data();
  size_ = used;
}

InputFile::~InputFile() {
  if (map_) ::munmap(map_, size_);
}

void ByteSink::write(const void* data, std::size_t n) {
  const char* p = static_cast<const char*>(data);
  const std::size_t room = std::size_t(buffer_.get() + kBufferSize - cur_);
  if (n <= room) {
    std::memcpy(cur_, p, n);
    cur_ += n;
    return;
  }
  flush();
  if (n >= kBufferSize) {
    drain(p, n);
    return;
  }
  std::memcpy(cur_, p, n);
  cur_ += n;
}

void ByteSink::flush() {
  const std::size_t n = std::size_t(cur_ - buffer_.get());
  cur_ = buffer_.get();  // reset first: drain() may throw, and the bytes are then abandoned
  if (n) drain(buffer_.get(), n);
}

void MemorySink::drain(const char* data, std::size_t n) {
  const auto* b = reinterpret_cast<const std::byte*>(data);
  bytes_.insert(bytes_.end(), b, b + n);
}

AtomicFileSink::AtomicFileSink(std::string path) : path_(std::move(path)) {
  namespace fs = std::filesystem;
  target_ = follow_links(path_);  // "dir/" stays as it is (no file name): refused below
  const fs::path target(target_);
  struct stat existing {};
  const bool exists = ::stat(target_.c_str(), &existing) == 0;
  if (!target.has_filename() || (exists && S_ISDIR(existing.st_mode)))
    throw IoError(path_ + ": not a file path (it names a folder)");
  const fs::path dir = target.parent_path();
  // An existing file the user may not write is not replaced (the rename would only need the
  // folder's permission). Root passes access(W_OK) for any file: a mode without any write bit
  // counts as read-only too.
  const bool regular = exists && S_ISREG(existing.st_mode);
  if (regular && (::access(target_.c_str(), W_OK) != 0 || (existing.st_mode & 0222) == 0))
    throw IoError(path_ + ": exists and is read-only; not replaced");
  // The rename would put a regular file in place of a FIFO, a device or a socket (as root, of
  // /dev/null itself through a link).
  if (exists && !regular)
    throw IoError(path_ + ": exists and is not a regular file (a FIFO, device or socket); not "
                  "replaced");
  std::error_code ec;
  if (!dir.empty() && !fs::exists(dir, ec) && !ec)
    throw IoError(path_ + ": the folder " + dir.string() + " does not exist");
  // The rename would fail on a name past the folder's limit (after the work, for a caller that
  // checked first): refused now.
  const long name_max = ::pathconf(dir.empty() ? "." : dir.c_str(), _PC_NAME_MAX);
  const std::size_t name_size = target.filename().string().size();
  if (name_max > 0 && name_size > std::size_t(name_max))
    throw IoError(path_ + ": the file name has " + std::to_string(name_size) +
                  " bytes, more than the folder allows (" + std::to_string(name_max) + ")");
  static std::atomic<unsigned> counter{0};
  // O_EXCL: never reuse or clobber another writer's temporary file; a clash just tries the
  // next counter value.
  for (int attempt = 0;; ++attempt) {
    std::string name(1, '.');  // appended piecewise: GCC 12 warns (-Wrestrict) on "." + s
    const std::string tail =
        ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
    // A name near the folder's limit (NAME_MAX, 255 bytes here) leaves no room for the suffix.
    name += target.filename().string().size() + tail.size() < 255 ? target.filename().string()
                                                                    : std::string("psm");
    name += tail;
    temp_ = (dir / name).string();
    // Registered before open(), not after: a signal that arrives during open() is handled as the
    // call returns, before any next statement (registered after, 4 of 100 kills of `psm convert`
    // in the write left the file). A failed open unregisters it; a handler running in between
    // can only unlink a file of this process's own pid-specific name, left by a dead one.
    slot_ = register_temp(temp_);
    fd_ = ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd_ >= 0) break;
    const int err = errno;
    unregister_temp(slot_);
    slot_ = -1;
    if (err != EEXIST || attempt >= 100)
      throw IoError(path_ + ": cannot create temporary file " + temp_ + ": " + errno_text(err));
  }
  // Keep the permissions of a file being replaced (best effort: a new file gets 0666 & ~umask).
  if (regular) (void)::fchmod(fd_, existing.st_mode & 07777);
}

AtomicFileSink::~AtomicFileSink() {
  if (fd_ >= 0) {
    ::close(fd_);
    ::unlink(temp_.c_str());
  }
  unregister_temp(slot_);
}

void AtomicFileSink::fail(const std::string& what, int err) {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
  ::unlink(temp_.c_str());
  throw IoError(path_ + ": " + what + ": " + errno_text(err));
}

void AtomicFileSink::drain(const char* data, std::size_t n) {
  if (fd_ < 0) throw IoError(path_ + ": write after failure");
  while (n > 0) {
    const ssize_t put = ::write(fd_, data, n);
    if (put < 0) {
      if (errno == EINTR) continue;
      fail("write failed", errno);
    }
    if (put == 0) fail("write failed", ENOSPC);
    data += put;
    n -= std::size_t(put);
  }
}

void AtomicFileSink::commit_file() {
  flush();
  // On the disk before the rename: otherwise a crash soon after can leave the new name on an
  // empty or partial file (file systems may order the rename before the data). EINVAL: a file
  // system without sync (the data then has nowhere more durable to go).
  if (::fsync(fd_) != 0 && errno != EINVAL) fail("fsync failed", errno);
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(temp_.c_str());
    throw IoError(path_ + ": close failed: " + errno_text(err));
  }
  if (::rename(temp_.c_str(), target_.c_str()) != 0) {
    const int err = errno;
    ::unlink(temp_.c_str());
    throw IoError(path_ + ": cannot rename " + temp_ + " into place: " + errno_text(err));
  }
  // The rename itself is durable once the folder is synced; the file is complete either way.
  const std::string dir = std::filesystem::path(target_).parent_path().string();
  const int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    (void)::fsync(dfd);
    ::close(dfd);
  }
}

}  // namespace psm::io::detail

namespace psm::io {

void write_file(const std::string& path, Span<const std::byte> bytes) {
  detail::AtomicFileSink sink(path);
  sink.write(bytes.data(), bytes.size());
  sink.commit_file();
}

void remove_partial_outputs() noexcept {
  for (detail::TempSlot& t : detail::temp_slots) {
    // Counted in as a reader of the path (state 2 + k), unless the slot is free or being filled;
    // other cleanups reading it at the same time unlink it too (a second unlink is harmless).
    int s = t.state.load();
    while (s >= 2 && !t.state.compare_exchange_weak(s, s + 1)) {
    }
    if (s < 2) continue;
    ::unlink(t.path);
    t.state.fetch_sub(1);
  }
}

namespace {
extern "C" void remove_and_reraise(int sig) {
  remove_partial_outputs();
  std::raise(sig);  // SA_RESETHAND: the default action, once this handler returns
}
}  // namespace

void remove_partial_outputs_on_signals() {
  struct sigaction sa {};
  sa.sa_handler = remove_and_reraise;
  sa.sa_flags = SA_RESETHAND;
  sigemptyset(&sa.sa_mask);  // the three blocked while one is handled: no nesting on a thread
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) sigaddset(&sa.sa_mask, sig);
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(sig, &sa, nullptr);
}

}  // namespace psm::io
