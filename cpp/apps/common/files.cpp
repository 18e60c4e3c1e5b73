#include "common/files.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "common/app_util.hpp"

namespace quadpath::apps {
namespace {

const char* kind_of(mode_t mode) noexcept {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

std::string size_text(std::size_t bytes) {
  if (bytes >= (std::size_t{1} << 20)) return std::to_string(bytes >> 20) + " MiB";
  if (bytes >= (std::size_t{1} << 10)) return std::to_string(bytes >> 10) + " KiB";
  return std::to_string(bytes) + " bytes";
}

/// Closes a descriptor on every way out.
struct Fd {
  int fd;
  ~Fd() {
    if (fd >= 0) close(fd);
  }
};

}  // namespace

std::string read_user_file(const std::string& path, std::size_t max_bytes, const std::string& what) {
  const std::string where = "cannot read " + what + " '" + path + "': ";
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) throw UsageError(where + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) throw UsageError(where + "it is " + kind_of(st.st_mode) + ", not a regular file");
  // O_NONBLOCK: a FIFO put in its place after the stat() cannot make open() wait for a writer.
  Fd f{open(path.c_str(), O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC)};
  if (f.fd < 0) throw UsageError(where + std::strerror(errno));
  if (fstat(f.fd, &st) != 0) throw UsageError(where + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) throw UsageError(where + "it is " + kind_of(st.st_mode) + ", not a regular file");
  if (static_cast<unsigned long long>(st.st_size) > max_bytes) {
    throw UsageError(where + "it is " + size_text(static_cast<std::size_t>(st.st_size)) + ", more than the " +
                     size_text(max_bytes) + " allowed");
  }
  std::string text;
  text.resize(static_cast<std::size_t>(st.st_size));
  std::size_t got = 0;
  for (;;) {
    if (got == text.size()) {
      // At the size stat() gave: a small read tells the end, so the text is never copied to grow it (a 60 MB
      // file costs 60 MB, not twice that); a file that grew while being read is appended to, within the limit.
      char more[4096];
      const ssize_t m = read(f.fd, more, sizeof(more));
      if (m < 0) {
        if (errno == EINTR) continue;
        throw UsageError(where + std::strerror(errno));
      }
      if (m == 0) break;
      if (text.size() + static_cast<std::size_t>(m) > max_bytes) {
        throw UsageError(where + "it is more than the " + size_text(max_bytes) + " allowed");
      }
      text.append(more, static_cast<std::size_t>(m));
      got = text.size();
      continue;
    }
    const ssize_t n = read(f.fd, &text[got], text.size() - got);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw UsageError(where + std::strerror(errno));
    }
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  text.resize(got);
  if (got > max_bytes) throw UsageError(where + "it is more than the " + size_text(max_bytes) + " allowed");
  return text;
}

void check_output_path(const std::string& path, const std::string& what) {
  const std::string where = what + " '" + path + "': ";
  if (path.empty()) throw UsageError(what + ": empty file name");
  struct stat st {};
  if (lstat(path.c_str(), &st) == 0) {
    if (!S_ISREG(st.st_mode)) throw UsageError(where + "is " + kind_of(st.st_mode) + ", not a regular file to write");
    if (access(path.c_str(), W_OK) != 0) throw UsageError(where + std::strerror(errno));
    return;
  }
  if (errno != ENOENT) throw UsageError(where + std::strerror(errno));
  const auto slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  if (stat(dir.c_str(), &st) != 0) throw UsageError(where + "folder '" + dir + "': " + std::strerror(errno));
  if (!S_ISDIR(st.st_mode)) throw UsageError(where + "'" + dir + "' is not a folder");
  if (access(dir.c_str(), W_OK) != 0) throw UsageError(where + "folder '" + dir + "': " + std::strerror(errno));
}

std::string write_output_file(const std::string& path, const std::string& text) {
  // O_NOFOLLOW: never through a symlink; O_NONBLOCK: a FIFO without a reader fails (ENXIO) instead of waiting.
  Fd f{open(path.c_str(), O_WRONLY | O_CREAT | O_NOFOLLOW | O_NONBLOCK | O_NOCTTY | O_CLOEXEC, 0644)};
  if (f.fd < 0) return std::strerror(errno);
  struct stat st {};
  if (fstat(f.fd, &st) != 0) return std::strerror(errno);
  if (!S_ISREG(st.st_mode)) return std::string("is ") + kind_of(st.st_mode) + ", not a regular file";
  if (ftruncate(f.fd, 0) != 0) return std::strerror(errno);
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = write(f.fd, text.data() + done, text.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      return std::strerror(errno);
    }
    done += static_cast<std::size_t>(n);
  }
  return {};
}

}  // namespace quadpath::apps
