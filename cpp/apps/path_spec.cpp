#include "path_spec.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "app_util.hpp"

namespace quadpath::apps {

std::string read_path_file(const std::string& file, std::size_t max_bytes) {
  // O_NONBLOCK: opening a FIFO never waits for a writer; it is then refused as not a regular file.
  const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw UsageError("cannot read path file '" + file + "': " + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw UsageError("cannot read path file '" + file + "': not a regular file");
  }
  if (static_cast<unsigned long long>(st.st_size) > max_bytes) {
    ::close(fd);
    throw UsageError("path file '" + file + "' is " + std::to_string(st.st_size) +
                     " bytes, more than PathOptions.max_file_bytes = " + std::to_string(max_bytes));
  }
  std::string text;
  text.resize(static_cast<std::size_t>(st.st_size));
  std::size_t got = 0;
  while (got < text.size()) {
    const ssize_t r = ::read(fd, &text[got], text.size() - got);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    got += static_cast<std::size_t>(r);
  }
  ::close(fd);
  text.resize(got);
  return text;
}

Path make_path(const std::string& spec, const PathOptions& options, int closed_file) {
  try {
    return quadpath::make_path(spec, options, read_path_file, closed_file);
  } catch (const PathSpecError& e) {
    throw UsageError(e.what());
  }
}

Path make_path(const std::string& spec, double spacing, int closed_file) {
  PathOptions options;
  options.spacing = spacing;
  return make_path(spec, options, closed_file);
}

std::string builtin_path_help() { return path_spec_help("                         "); }

}  // namespace quadpath::apps
