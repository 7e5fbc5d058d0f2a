#include "facecast/shared/files.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

namespace facecast {
namespace {

std::string Describe(const std::filesystem::path& path, const char* what) {
  return path.string() + ": " + what + ": " + std::strerror(errno);
}

}  // namespace

Result<std::string> ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(Describe(path, "cannot open for reading"));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return Status::Error(Describe(path, "read failed"));
  return buffer.str();
}

Status WriteFileAtomically(const std::filesystem::path& path, std::string_view contents,
                           std::uint32_t mode) {
  std::filesystem::path folder = path.parent_path();
  if (folder.empty()) folder = ".";
  std::random_device entropy;
  std::string temporary_name = path.filename().string();
  temporary_name.insert(0, 1, '.');
  temporary_name.append(".tmp").append(std::to_string(entropy()));
  std::filesystem::path temporary = folder / temporary_name;
  int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, mode);
  if (fd < 0) return Status::Error(Describe(temporary, "cannot create"));
  const char* data = contents.data();
  std::size_t left = contents.size();
  while (left > 0) {
    ssize_t n = ::write(fd, data, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      Status error = Status::Error(Describe(path, "write failed"));
      ::close(fd);
      ::unlink(temporary.c_str());
      return error;
    }
    data += n;
    left -= static_cast<std::size_t>(n);
  }
  // fchmod as well as open's mode: the umask must not widen or narrow what the caller asked for.
  if (::fchmod(fd, mode) != 0 || ::fsync(fd) != 0) {
    Status error = Status::Error(Describe(path, "flush failed"));
    ::close(fd);
    ::unlink(temporary.c_str());
    return error;
  }
  ::close(fd);
  if (::rename(temporary.c_str(), path.c_str()) != 0) {
    Status error = Status::Error(Describe(path, "cannot rename into place"));
    ::unlink(temporary.c_str());
    return error;
  }
  int dir = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir >= 0) {
    ::fsync(dir);
    ::close(dir);
  }
  return Status::Ok();
}

}  // namespace facecast
