// File output that never leaves a half-written file behind: write to PATH.tmp, fsync, rename over
// PATH, fsync the directory. Every failure (a full disk, a file-size limit, a missing directory)
// throws std::runtime_error naming the file and the reason; the previous PATH stays intact.
// PATH is first resolved by output_target(): through symbolic links, and written in place when it
// is not a regular file (/dev/null, a FIFO, a terminal), which a rename would replace.
#pragma once
#include <signal.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace lander::learn {

// Text quoted from the input in an error message, kept on one line: control characters become '?',
// and more than `max` bytes are cut with "...".
std::string printable(std::string_view text, std::size_t max = 80);
// A path in an error message: its control characters made '?' (a newline in a name would split the
// one-line error, an escape sequence reach the terminal), never cut.
inline std::string printable_path(const std::filesystem::path& path) { return printable(path.string(), ~std::size_t{0}); }

// A temporary file (or an emptied scratch directory) that a SIGINT or SIGTERM ending the process
// removes first, for as long as this object lives (StopSignals: outside a scope those signals end
// the process). At most 64 at a time; beyond, a path is simply not covered. SIGKILL leaves them.
class RemovedOnSignal {
 public:
  RemovedOnSignal() = default;
  explicit RemovedOnSignal(const std::filesystem::path& path, bool directory = false);
  ~RemovedOnSignal() { release(); }
  RemovedOnSignal(const RemovedOnSignal&) = delete;
  RemovedOnSignal& operator=(const RemovedOnSignal&) = delete;
  RemovedOnSignal(RemovedOnSignal&& other) noexcept : slot_(other.slot_) { other.slot_ = -1; }
  RemovedOnSignal& operator=(RemovedOnSignal&& other) noexcept;
  void release();  // no longer removed (renamed into place, or removed by its owner)

 private:
  int slot_ = -1;
};

// Where output to `path` goes. A symbolic link is followed to the file it names (which may not
// exist yet), so that the link stays a link. An existing file that is not a regular file is
// written in place, never renamed over: a rename would put a regular file where a device, FIFO or
// socket was. The standard streams by name (/dev/stdout, /dev/stderr, /dev/fd/N, /proc/self/fd/N,
// or a link to one) are the process's own descriptors, written in place: reopening them would
// start a file that the shell opened for appending at its first byte, and renaming over such a
// file would unlink the shell's. A directory throws std::runtime_error "cannot write 'PATH': Is a
// directory", a loop of links "... Too many levels of symbolic links".
struct OutputTarget {
  std::filesystem::path path;       // `path` through its links
  std::filesystem::path temporary;  // PATH.tmp, renamed over path when complete; empty: in place
  int descriptor = -1;              // >= 0: a standard stream by name, written through a duplicate
  // What the writes go to, and what their errors name.
  const std::filesystem::path& written() const { return temporary.empty() ? path : temporary; }
  // Opens it for writing (the temporary created empty, and from then on removed by a signal that
  // ends the process, until commit() renames it); -1 with errno on failure. A FIFO that no process
  // reads is waited for at most 2 s, then ETIMEDOUT (output_error_text says what it means).
  int open();
  // Completes the output written to `fd` (from open()) and closes it: the temporary is synced,
  // renamed over path and its directory synced; in place, it is only closed. Returns 0, or the
  // errno of the step that failed, with `failure` set to what failed ("cannot sync 'PATH.tmp'").
  // The fd is closed either way.
  int commit(int fd, std::string& failure);

  RemovedOnSignal temporary_on_signal;  // the temporary once open() has created it
};
OutputTarget output_target(const std::filesystem::path& path);
// The same without throwing: 0, or the errno of the refusal (EISDIR, ELOOP).
int output_target(const std::filesystem::path& path, OutputTarget& out);
// strerror, except for open()'s ETIMEDOUT: "no process read from this FIFO within 2 s".
std::string output_error_text(int error);

// Called by the signal handler before the signal ends the process: async-signal-safe. A child
// registered with kill_child_on_signal is killed and reaped first (it could still create the files),
// then every file is unlinked, then the directories are removed.
void remove_temporaries_on_signal();
// The child process (gnuplot) that a signal ending lander must end first; 0: none.
void kill_child_on_signal(int pid);

// SIGINT, SIGTERM and SIGHUP held back for a scope, so that a file is created and registered with
// RemovedOnSignal (or a child started and registered) before a signal can end the process.
class SignalsHeld {
 public:
  SignalsHeld();
  ~SignalsHeld();
  SignalsHeld(const SignalsHeld&) = delete;
  SignalsHeld& operator=(const SignalsHeld&) = delete;
  // For a child forked in the scope, before its exec: the mask the process had.
  void restore_in_child() const;

 private:
  sigset_t previous_;
};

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

// fsync of a file or a directory by name. Throws std::runtime_error "cannot open 'PATH': REASON" or
// "cannot sync 'PATH': REASON".
void sync_path(const std::filesystem::path& path);

// What a file input may be, so that no input costs unbounded memory or time or blocks forever:
// /dev/zero, a sparse file, a FIFO that nothing writes to.
struct InputKind {
  const char* name;          // ends the refusals: "... the limit for a policy blob"
  std::uint64_t max_bytes;   // more is refused: from st_size before a regular file is read, while reading anything else
  bool regular_only = false; // a pipe or a device makes no sense here (a run directory's files)
};
// No limit: for files a caller wrote itself (tests). Every input of the tool has a kind of its own.
inline constexpr InputKind kAnyInput{"a file", ~std::uint64_t{0}};

// A file open for reading as an input of `kind`. Every error is a std::runtime_error "PATH: ...":
// "is a directory", "cannot read: REASON", "KIND must be a regular file", "more than N bytes, the
// limit for KIND", "no process wrote to this FIFO within 2 s".
class InputFile {
 public:
  // Opening never blocks: O_NONBLOCK, cleared once the file is open and checked.
  InputFile(const std::filesystem::path& path, const InputKind& kind);
  ~InputFile();
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  // Reads up to `n` bytes into `p`, fewer only at the end of the file; returns how many.
  std::size_t read(void* p, std::size_t n);
  // Appends to `out` until it holds `until` bytes or the file ends.
  void append(std::vector<std::uint8_t>& out, std::uint64_t until = ~std::uint64_t{0});
  bool regular() const { return regular_; }
  std::uint64_t size() const { return size_; }  // st_size of a regular file; 0 otherwise

 private:
  static constexpr int kFifoWriterWaitMs = 2000;
  [[noreturn]] void fail(const std::string& what);
  std::string too_large() const;
  std::filesystem::path path_;
  InputKind kind_;
  int fd_ = -1;
  bool regular_ = false, fifo_ = false, waited_ = false;
  std::uint64_t size_ = 0, read_ = 0;
};

std::string read_text_file(const std::filesystem::path& path, const InputKind& kind = kAnyInput);  // read_binary_file() as text
// The whole file as bytes, through InputFile.
std::vector<std::uint8_t> read_binary_file(const std::filesystem::path& path, const InputKind& kind = kAnyInput);
[[noreturn]] void throw_io_error(std::string_view what, const std::filesystem::path& path);
// Writes all `size` bytes to `fd` (retrying short writes and EINTR); returns 0, or the errno of the
// write that failed.
int write_all(int fd, const void* data, std::size_t size);

// An exclusive advisory lock (flock) held for the object's life, on PATH: an existing directory is
// locked itself (nothing is added to it), anything else is a lock file, created if missing. When
// another process holds it, the constructor throws std::runtime_error(busy_message).
class ExclusiveLock {
 public:
  ExclusiveLock(const std::filesystem::path& path, const std::string& busy_message);
  ~ExclusiveLock();
  ExclusiveLock(const ExclusiveLock&) = delete;
  ExclusiveLock& operator=(const ExclusiveLock&) = delete;
  // The locked descriptor (close-on-exec): a child given it holds the lock until it exits too.
  int fd() const { return fd_; }

 private:
  int fd_ = -1;
};

}  // namespace lander::learn
