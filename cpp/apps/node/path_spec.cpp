#include "node/path_spec.hpp"

#include "common/app_util.hpp"
#include "common/files.hpp"

namespace quadpath::apps {

std::string read_path_file(const std::string& file, std::size_t max_bytes) {
  return read_user_file(file, max_bytes, "path file");  // a regular file of at most PathOptions::max_file_bytes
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
