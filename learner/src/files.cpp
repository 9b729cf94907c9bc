#include "lander/learn/files.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>

namespace lander::learn {

std::string printable(std::string_view text, std::size_t max) {
  const std::string_view head = text.substr(0, max);
  std::string out;
  for (std::size_t i = 0; i < head.size();) {
    const auto byte = [&head](std::size_t k) { return k < head.size() ? static_cast<unsigned char>(head[k]) : 0u; };
    const unsigned c = byte(i);
    // Well-formed UTF-8 is kept (legends may be any language); control characters, C1 controls and
    // stray bytes (a binary file's) become '?'.
    std::size_t n = c < 0x80 ? 1 : c >= 0xC2 && c <= 0xDF ? 2 : c >= 0xE0 && c <= 0xEF ? 3 : c >= 0xF0 && c <= 0xF4 ? 4 : 0;
    const unsigned lo = c == 0xE0 ? 0xA0 : c == 0xF0 ? 0x90 : 0x80, hi = c == 0xED ? 0x9F : c == 0xF4 ? 0x8F : 0xBF;
    if (n > 1 && !(byte(i + 1) >= lo && byte(i + 1) <= hi)) n = 0;
    for (std::size_t k = 2; k < n; ++k) {
      if (byte(i + k) < 0x80 || byte(i + k) > 0xBF) n = 0;
    }
    const bool control = c < 0x20 || c == 0x7f || (c == 0xC2 && byte(i + 1) < 0xA0);
    if (n == 0 || control) {
      out += '?';
      ++i;
    } else {
      out.append(head.substr(i, n));
      i += n;
    }
  }
  if (text.size() > max) out += "...";
  return out;
}

namespace {

// Each slot holds a path the handler may read at any moment: a heap copy, published by a release
// store and taken back by an exchange before it is freed, so the handler never sees a freed one.
struct TemporarySlot {
  std::atomic<char*> path{nullptr};
  std::atomic<bool> directory{false};
};
constexpr int kTemporarySlots = 64;
TemporarySlot g_temporaries[kTemporarySlots];

}  // namespace

RemovedOnSignal::RemovedOnSignal(const std::filesystem::path& path, bool directory) {
  const std::string& p = path.native();
  for (int i = 0; i < kTemporarySlots; ++i) {
    if (g_temporaries[i].path.load() != nullptr) continue;
    char* copy = static_cast<char*>(std::malloc(p.size() + 1));
    if (copy == nullptr) return;
    std::memcpy(copy, p.c_str(), p.size() + 1);
    g_temporaries[i].directory.store(directory);
    char* expected = nullptr;
    if (g_temporaries[i].path.compare_exchange_strong(expected, copy)) {
      slot_ = i;
      return;
    }
    std::free(copy);
  }
}

RemovedOnSignal& RemovedOnSignal::operator=(RemovedOnSignal&& other) noexcept {
  if (this != &other) {
    release();
    slot_ = other.slot_;
    other.slot_ = -1;
  }
  return *this;
}

void RemovedOnSignal::release() {
  if (slot_ < 0) return;
  std::free(g_temporaries[slot_].path.exchange(nullptr));
  slot_ = -1;
}

namespace {
std::atomic<int> g_child_on_signal{0};
}  // namespace

void kill_child_on_signal(int pid) { g_child_on_signal.store(pid); }

SignalsHeld::SignalsHeld() {
  sigset_t held;
  sigemptyset(&held);
  sigaddset(&held, SIGINT);
  sigaddset(&held, SIGTERM);
  sigaddset(&held, SIGHUP);
  ::pthread_sigmask(SIG_BLOCK, &held, &previous_);
}

SignalsHeld::~SignalsHeld() { ::pthread_sigmask(SIG_SETMASK, &previous_, nullptr); }

void SignalsHeld::restore_in_child() const { ::sigprocmask(SIG_SETMASK, &previous_, nullptr); }

void remove_temporaries_on_signal() {
  if (const int child = g_child_on_signal.load(); child > 0) {
    ::kill(child, SIGKILL);
    ::waitpid(child, nullptr, 0);
  }
  for (const bool directories : {false, true}) {
    for (TemporarySlot& slot : g_temporaries) {
      const char* p = slot.path.load();
      if (p != nullptr && slot.directory.load() == directories) directories ? ::rmdir(p) : ::unlink(p);
    }
  }
}

void throw_io_error(std::string_view what, const std::filesystem::path& path) {
  throw std::runtime_error(std::string(what) + " '" + printable_path(path) + "': " + std::strerror(errno));
}

namespace {

// fsync of a file or directory by name: 0, or the errno, with `failure` naming the step.
int sync_named(const std::filesystem::path& path, std::string& failure) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  int error = 0;
  if (fd < 0 || ::fsync(fd) != 0) {
    error = errno;
    failure = std::string(fd < 0 ? "cannot open" : "cannot sync") + " '" + printable_path(path) + "'";
  }
  if (fd >= 0) ::close(fd);
  return error;
}

}  // namespace

namespace {

// The descriptor a path names when it is one of the process's standard streams by name.
int standard_stream(const std::filesystem::path& path) {
  const std::string p = path.lexically_normal().string();
  if (p == "/dev/stdout") return 1;
  if (p == "/dev/stderr") return 2;
  for (const std::string& prefix : {std::string("/dev/fd/"), std::string("/proc/self/fd/"),
                                   "/proc/" + std::to_string(::getpid()) + "/fd/"}) {
    if (p.size() <= prefix.size() || p.size() > prefix.size() + 9 || p.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string digits = p.substr(prefix.size());
    if (std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) return std::stoi(digits);
  }
  return -1;
}

// How long an output waits for a FIFO's reader, as an input waits for its writer.
constexpr int kFifoWaitMs = 2000;

}  // namespace

int output_target(const std::filesystem::path& path, OutputTarget& out) {
  namespace fs = std::filesystem;
  out = OutputTarget{};
  out.path = path;
  std::error_code ec;
  // At most 40 links, as the kernel resolves them (a loop ends as "too many levels").
  for (int hops = 0;; ++hops) {
    out.descriptor = standard_stream(out.path);
    if (out.descriptor >= 0) return 0;
    if (!fs::is_symlink(fs::symlink_status(out.path, ec))) break;
    if (hops == 40) return ELOOP;
    const fs::path next = fs::read_symlink(out.path, ec);
    if (ec) break;
    out.path = next.is_absolute() ? next : out.path.parent_path() / next;
  }
  struct stat st {};
  const bool exists = ::stat(out.path.c_str(), &st) == 0;
  if (exists && S_ISDIR(st.st_mode)) return EISDIR;
  if (!exists || S_ISREG(st.st_mode)) {
    out.temporary = out.path;
    out.temporary += ".tmp";
  }
  return 0;
}

OutputTarget output_target(const std::filesystem::path& path) {
  OutputTarget out;
  errno = output_target(path, out);
  if (errno != 0) throw_io_error("cannot write", path);
  return out;
}

std::string output_error_text(int error) {
  return error == ETIMEDOUT ? "no process read from this FIFO within " + std::to_string(kFifoWaitMs / 1000) + " s"
                            : std::strerror(error);
}

int OutputTarget::open() {
  if (descriptor >= 0) return ::fcntl(descriptor, F_DUPFD_CLOEXEC, 0);
  if (!temporary.empty()) {
    temporary_on_signal = RemovedOnSignal(temporary);  // before the file exists: a signal never leaves it
    return ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  }
  // In place: without O_NONBLOCK the open of a FIFO that no process reads would wait for ever;
  // with it, it fails with ENXIO until a reader comes.
  for (int waited = 0;; waited += 10) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_NONBLOCK | O_CLOEXEC);
    if (fd >= 0) {
      const int flags = ::fcntl(fd, F_GETFL);
      if (flags < 0 || ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK) != 0) {
        const int error = errno;
        ::close(fd);
        errno = error;
        return -1;
      }
      return fd;
    }
    if (errno != ENXIO) return -1;
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0 || !S_ISFIFO(st.st_mode)) {
      errno = ENXIO;  // a device without its driver, not a FIFO
      return -1;
    }
    if (waited >= kFifoWaitMs) {
      errno = ETIMEDOUT;
      return -1;
    }
    ::usleep(10000);
  }
}

AtomicFile::AtomicFile(std::filesystem::path path) : target_(output_target(path)) {
  fd_ = target_.open();
  if (fd_ < 0) {
    const int error = errno;
    throw std::runtime_error(std::string(target_.temporary.empty() ? "cannot open" : "cannot create") + " '" +
                             printable_path(target_.written()) + "': " + output_error_text(error));
  }
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_ && !target_.temporary.empty()) ::unlink(target_.temporary.c_str());
}

int write_all(int fd, const void* data, std::size_t size) {
  const char* p = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t n = ::write(fd, p, size);
    if (n < 0) {
      if (errno == EINTR) continue;
      return errno;
    }
    p += n;
    size -= static_cast<std::size_t>(n);
  }
  return 0;
}

void AtomicFile::write(const void* data, std::size_t size) {
  const int error = write_all(fd_, data, size);
  if (error != 0) {
    errno = error;
    throw_io_error("cannot write", target_.written());
  }
}

int OutputTarget::commit(int fd, std::string& failure) {
  const auto fail = [&failure](const char* step, const std::filesystem::path& file) {
    const int error = errno;
    failure = std::string(step) + " '" + printable_path(file) + "'";
    return error;
  };
  if (!temporary.empty() && ::fsync(fd) != 0) {
    const int error = fail("cannot sync", temporary);
    ::close(fd);
    return error;
  }
  // In place (a device or FIFO) there is nothing to sync or rename.
  if (::close(fd) != 0) return fail("cannot close", written());
  if (temporary.empty()) return 0;
  if (::rename(temporary.c_str(), path.c_str()) != 0) return fail("cannot rename into place", path);
  temporary_on_signal.release();  // no longer a temporary: the output itself
  return sync_named(path.has_parent_path() ? path.parent_path() : std::filesystem::path("."), failure);
}

void AtomicFile::commit() {
  std::string failure;
  const int error = target_.commit(fd_, failure);
  fd_ = -1;
  if (error != 0) throw std::runtime_error(failure + ": " + std::strerror(error));
  committed_ = true;
}

void write_file_atomically(const std::filesystem::path& path, std::string_view content) {
  AtomicFile f(path);
  f.write(content);
  f.commit();
}

void sync_path(const std::filesystem::path& path) {
  std::string failure;
  const int error = sync_named(path, failure);
  if (error != 0) throw std::runtime_error(failure + ": " + std::strerror(error));
}

std::string read_text_file(const std::filesystem::path& path, const InputKind& kind) {
  const std::vector<std::uint8_t> bytes = read_binary_file(path, kind);  // one reader, one message shape
  return std::string(bytes.begin(), bytes.end());
}

ExclusiveLock::ExclusiveLock(const std::filesystem::path& path, const std::string& busy_message) {
  const bool directory = std::filesystem::is_directory(path);
  fd_ = directory ? ::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC)
                  : ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) throw_io_error("cannot open", path);
  if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    ::close(fd_);
    if (err == EWOULDBLOCK) throw std::runtime_error(busy_message);
    errno = err;
    throw_io_error("cannot lock", path);
  }
}

ExclusiveLock::~ExclusiveLock() { ::close(fd_); }

InputFile::InputFile(const std::filesystem::path& path, const InputKind& kind) : path_(path), kind_(kind) {
  // Plain read(2), not an ifstream: a directory opens as a stream and then fails with a message
  // that names neither the file nor the problem. O_NONBLOCK: a FIFO's open waits for a writer.
  fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd_ < 0) fail("cannot read: " + std::string(std::strerror(errno)));
  struct stat st {};
  if (::fstat(fd_, &st) != 0) fail("cannot read: " + std::string(std::strerror(errno)));
  if (S_ISDIR(st.st_mode)) fail("is a directory");
  regular_ = S_ISREG(st.st_mode);
  fifo_ = S_ISFIFO(st.st_mode);
  if (kind.regular_only && !regular_) fail(std::string(kind.name) + " must be a regular file");
  size_ = regular_ ? static_cast<std::uint64_t>(st.st_size) : 0;
  if (size_ > kind.max_bytes) fail(too_large());
  const int flags = ::fcntl(fd_, F_GETFL);
  if (flags < 0 || ::fcntl(fd_, F_SETFL, flags & ~O_NONBLOCK) != 0) fail("cannot read: " + std::string(std::strerror(errno)));
}

InputFile::~InputFile() {
  if (fd_ >= 0) ::close(fd_);
}

std::string InputFile::too_large() const {
  return "more than " + std::to_string(kind_.max_bytes) + " bytes, the limit for " + kind_.name;
}

void InputFile::fail(const std::string& what) {
  if (fd_ >= 0) ::close(fd_);  // a throwing constructor runs no destructor
  fd_ = -1;
  throw std::runtime_error(printable_path(path_) + ": " + what);
}

std::size_t InputFile::read(void* p, std::size_t n) {
  std::size_t got = 0;
  while (got < n) {
    const ssize_t r = ::read(fd_, static_cast<char*>(p) + got, n - got);
    if (r < 0) {
      if (errno == EINTR) continue;
      fail("cannot read: " + std::string(std::strerror(errno)));
    }
    if (r == 0) {
      // A FIFO reads as ended while no process has it open for writing: give a writer that starts
      // beside us (`cat FILE > FIFO &`) a moment to open it, but not forever.
      if (fifo_ && read_ == 0 && !waited_) {
        waited_ = true;
        pollfd pfd{fd_, POLLIN, 0};
        int ready = 0;
        do {
          ready = ::poll(&pfd, 1, kFifoWriterWaitMs);
        } while (ready < 0 && errno == EINTR);
        if (ready > 0) continue;  // data, or a writer came and went
        fail("no process wrote to this FIFO within " + std::to_string(kFifoWriterWaitMs / 1000) + " s");
      }
      break;
    }
    got += static_cast<std::size_t>(r);
    read_ += static_cast<std::uint64_t>(r);
    if (read_ > kind_.max_bytes) fail(too_large());
  }
  return got;
}

void InputFile::append(std::vector<std::uint8_t>& out, std::uint64_t until) {
  // A regular file's size is known: one allocation, not a doubling vector's up to 2x.
  if (regular_ && size_ > read_) out.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(until, out.size() + (size_ - read_))));
  std::uint8_t buf[1 << 16];
  while (out.size() < until) {
    const std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(until - out.size(), sizeof buf));
    const std::size_t got = read(buf, want);
    out.insert(out.end(), buf, buf + got);
    if (got < want) break;
  }
}

std::vector<std::uint8_t> read_binary_file(const std::filesystem::path& path, const InputKind& kind) {
  InputFile in(path, kind);
  std::vector<std::uint8_t> bytes;
  in.append(bytes);
  return bytes;
}

}  // namespace lander::learn
