#include "cli/import_export_common.h"

#include <charconv>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <sys/stat.h>
#include <system_error>
#include <vector>

namespace palpation::cli::io {

namespace fs = std::filesystem;

Result<fs::path> check_new_out_dir(const std::string& out) {
  using R = Result<fs::path>;
  if (out.empty()) return R::failure("--out: empty path");
  fs::path p(out);
  if (p.filename().empty()) p = p.parent_path();  // "dir/" -> "dir"
  std::error_code ec;
  if (fs::exists(p, ec)) {
    if (!fs::is_directory(p, ec)) return R::failure("--out: " + out + " exists and is not a folder");
    if (!fs::is_empty(p, ec)) return R::failure("--out: " + out + " exists and is not empty");
  }
  return p;
}

Result<fs::path> make_partial_dir(const fs::path& out) {
  fs::path parent = out.has_parent_path() ? out.parent_path() : fs::path(".");
  std::error_code ec;
  fs::create_directories(parent, ec);
  std::string tmpl = (parent / (out.filename().string() + ".partial-XXXXXX")).string();
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  if (!::mkdtemp(buf.data()))
    return Result<fs::path>::failure("--out: cannot create a folder in " + parent.string() + " (" +
                                     std::strerror(errno) + ")");
  const mode_t mask = ::umask(0);  // mkdtemp makes 0700; a session folder gets the usual mode
  ::umask(mask);
  fs::permissions(buf.data(), static_cast<fs::perms>(0777 & ~mask), ec);
  return fs::path(buf.data());
}

Status publish(const fs::path& partial, const fs::path& out) {
  std::error_code ec;
  if (fs::exists(out, ec)) {
    if (!fs::is_directory(out, ec) || !fs::is_empty(out, ec))
      return Status::failure(out.string() + ": appeared while the session was written; left it alone");
    fs::remove(out, ec);
  }
  fs::rename(partial, out, ec);
  if (ec) return Status::failure(out.string() + ": cannot move the session into place (" + ec.message() + ")");
  return Status::success();
}

Result<std::string> read_text_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Result<std::string>::failure(path.string() + ": cannot open (" + std::strerror(errno) + ")");
  std::stringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return Result<std::string>::failure(path.string() + ": read failed");
  return ss.str();
}

}  // namespace palpation::cli::io
