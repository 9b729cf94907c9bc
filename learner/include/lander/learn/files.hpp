// File output that never leaves a half-written file behind: write to PATH.tmp, fsync, rename over
// PATH, fsync the directory. Every failure (a full disk, a file-size limit, a missing directory)
// throws std::runtime_error naming the file and the reason; the previous PATH stays intact.
// PATH is first resolved by output_target(): through symbolic links, and written in place when it
// is not a regular file (/dev/null, a FIFO, a terminal), which a rename would replace.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace lander::learn {

// Where output to `path` goes. A symbolic link is followed to the file it names (which may not
// exist yet), so that the link stays a link. An existing file that is not a regular file is
// written in place, never renamed over: a rename would put a regular file where a device, FIFO or
// socket was. A directory throws std::runtime_error "cannot write 'PATH': Is a directory".
struct OutputTarget {
  std::filesystem::path path;       // `path` through its links
  std::filesystem::path temporary;  // PATH.tmp, renamed over path when complete; empty: in place
  // What the writes go to, and what their errors name.
  const std::filesystem::path& written() const { return temporary.empty() ? path : temporary; }
  // Opens it for writing (the temporary created empty); -1 with errno on failure.
  int open() const;
  // Completes the output written to `fd` (from open()) and closes it: the temporary is synced,
  // renamed over path and its directory synced; in place, it is only closed. Returns 0, or the
  // errno of the step that failed, with `failure` set to what failed ("cannot sync 'PATH.tmp'").
  // The fd is closed either way.
  int commit(int fd, std::string& failure) const;
};
OutputTarget output_target(const std::filesystem::path& path);

class AtomicFile {
 public:
  explicit AtomicFile(std::filesystem::path path);
  ~AtomicFile();  // removes the temporary file unless commit() succeeded
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  void write(const void* data, std::size_t size);
  void write(std::string_view text) { write(text.data(), text.size()); }
  void commit();
  const std::filesystem::path& path() const { return target_.path; }

 private:
  OutputTarget target_;
  int fd_ = -1;
  bool committed_ = false;
};

void write_file_atomically(const std::filesystem::path& path, std::string_view content);
std::string read_text_file(const std::filesystem::path& path);  // read_binary_file() as text
// The whole file as bytes. Throws std::runtime_error "PATH: is a directory" or "PATH: cannot read: REASON".
std::vector<std::uint8_t> read_binary_file(const std::filesystem::path& path);
[[noreturn]] void throw_io_error(std::string_view what, const std::filesystem::path& path);
// Writes all `size` bytes to `fd` (retrying short writes and EINTR); returns 0, or the errno of the
// write that failed.
int write_all(int fd, const void* data, std::size_t size);
// Throws "WHAT 'PATH': Is a directory" when PATH is one: an ifstream opens a directory and reads it
// as empty.
void refuse_directory(std::string_view what, const std::filesystem::path& path);

// An exclusive advisory lock (flock) held for the object's life, on PATH: an existing directory is
// locked itself (nothing is added to it), anything else is a lock file, created if missing. When
// another process holds it, the constructor throws std::runtime_error(busy_message).
class ExclusiveLock {
 public:
  ExclusiveLock(const std::filesystem::path& path, const std::string& busy_message);
  ~ExclusiveLock();
  ExclusiveLock(const ExclusiveLock&) = delete;
  ExclusiveLock& operator=(const ExclusiveLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace lander::learn
