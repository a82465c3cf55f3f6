#pragma once
// Bytes in and out for the readers and writers: a read-only mapping of an input file, and a
// buffered byte sink that either fills memory or writes a temporary file renamed into place.

#include "engine/types.hpp"

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace psm::io::detail {

/// A whole input file as bytes: mmap'd when it is a regular file (reading from the page cache
/// without a copy), otherwise read into memory (pipes, character devices).
/// \throws IoError naming the path and strerror when it cannot be opened or read.
class InputFile {
public:
  explicit InputFile(const std::string& path);
  ~InputFile();
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  Span<const std::byte> bytes() const { return {data_, size_}; }

private:
  const std::byte* data_ = nullptr;
  std::size_t size_ = 0;
  void* map_ = nullptr;  // mmap'd region, or null when buffer_ holds the bytes
  std::vector<std::byte> buffer_;
};

/// Buffered output. Writers ask for room with reserve(n), fill it and commit(end); the buffer
/// goes to drain() a large chunk at a time, so the one virtual call is per chunk, not per value.
class ByteSink {
public:
  static constexpr std::size_t kBufferSize = std::size_t(1) << 18;
  static constexpr std::size_t kMaxReserve = 4096;  ///< the most one reserve() may ask for

  ByteSink() : buffer_(new char[kBufferSize]), cur_(buffer_.get()) {}
  virtual ~ByteSink() = default;
  ByteSink(const ByteSink&) = delete;
  ByteSink& operator=(const ByteSink&) = delete;

  /// Room for n <= kMaxReserve bytes at the returned pointer; commit() says how many were used.
  char* reserve(std::size_t n) {
    if (std::size_t(buffer_.get() + kBufferSize - cur_) < n) flush();
    return cur_;
  }
  void commit(char* end) { cur_ = end; }

  void write(const void* data, std::size_t n);
  void write(const std::string& s) { write(s.data(), s.size()); }

  /// Hands the buffered bytes to drain().
  void flush();

protected:
  virtual void drain(const char* data, std::size_t n) = 0;

private:
  std::unique_ptr<char[]> buffer_;
  char* cur_;
};

/// Collects everything in memory (write_mesh_to_memory, tests).
class MemorySink final : public ByteSink {
public:
  std::vector<std::byte> take() {
    flush();
    return std::move(bytes_);
  }

protected:
  void drain(const char* data, std::size_t n) override;

private:
  std::vector<std::byte> bytes_;
};

/// Writes `.<name>.tmp.<pid>.<counter>` beside `path`; commit() flushes it to the disk (fsync),
/// closes it and renames it onto path. Destroyed without commit() (an exception on the way), it
/// removes the temporary file, so a failed write never leaves a partial output and never touches
/// an existing one. A path that is a symbolic link is written through: the file it points to is
/// replaced and the link stays (renaming onto the link would turn it into a copy); the
/// temporary file then sits beside the target. Not followed: another user's link in a sticky
/// world-writable folder (as protected_symlinks).
class AtomicFileSink final : public ByteSink {
public:
  explicit AtomicFileSink(std::string path);
  ~AtomicFileSink() override;

  /// Flushes, syncs, closes and renames into place, then syncs the folder (best effort).
  /// \throws IoError (path, strerror) on any failure.
  void commit_file();

  const std::string& temp_path() const { return temp_; }

protected:
  void drain(const char* data, std::size_t n) override;

private:
  [[noreturn]] void fail(const std::string& what, int err);

  std::string path_, target_, temp_;  // target_: path_ with its symbolic links followed
  int fd_ = -1;
  int slot_ = -1;  // in the registry of remove_partial_outputs(), or -1
};

}  // namespace psm::io::detail
