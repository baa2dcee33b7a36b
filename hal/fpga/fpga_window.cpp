#include "hal/fpga/fpga_window.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace suture::fpga {
namespace {

size_t page_rounded(size_t bytes) {
  const long page = sysconf(_SC_PAGESIZE);
  const size_t p = page > 0 ? static_cast<size_t>(page) : 4096;
  return (bytes + p - 1) / p * p;
}

// A UIO device's first map: /sys/class/uio/<name>/maps/map0/size holds "0x...".
bool uio_map_size(const char* path, size_t* bytes, std::string* error) {
  const char* name = std::strrchr(path, '/');
  name = name ? name + 1 : path;
  char sysfs[512];
  std::snprintf(sysfs, sizeof sysfs, "/sys/class/uio/%s/maps/map0/size", name);
  std::FILE* f = std::fopen(sysfs, "r");
  if (!f) {
    *error = std::string(path) + ": a character device but not a UIO device with a map 0 (" + sysfs + ": " +
             std::strerror(errno) + ")";
    return false;
  }
  char text[64] = {};
  const bool ok = std::fgets(text, sizeof text, f) != nullptr;
  std::fclose(f);
  char* end = nullptr;
  const unsigned long long value = ok ? std::strtoull(text, &end, 0) : 0;
  if (!ok || end == text) {
    *error = std::string(sysfs) + ": not a size";
    return false;
  }
  *bytes = static_cast<size_t>(value);
  return true;
}

bool map(int fd, size_t bytes, const char* path, Window* window, std::string* error) {
  const size_t length = page_rounded(bytes);
  void* base = mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  if (base == MAP_FAILED) {
    *error = std::string(path) + ": mmap of " + std::to_string(length) + " bytes failed: " + std::strerror(errno);
    return false;
  }
  window->base = static_cast<volatile uint8_t*>(base);
  window->mapped_bytes = length;
  return true;
}

}  // namespace

bool open_window(const char* path, size_t needed, Window* window, std::string* error) {
  *window = Window{};
  const int fd = open(path, O_RDWR | O_CLOEXEC);
  if (fd < 0) {
    *error = std::string(path) + ": cannot open the register window: " + std::strerror(errno);
    return false;
  }
  struct stat st;
  if (fstat(fd, &st) != 0) {
    *error = std::string(path) + ": cannot stat: " + std::strerror(errno);
    close(fd);
    return false;
  }
  size_t available = 0;
  if (S_ISCHR(st.st_mode)) {
    if (!uio_map_size(path, &available, error)) {
      close(fd);
      return false;
    }
  } else {
    available = static_cast<size_t>(st.st_size);
  }
  if (available < needed) {
    char text[200];
    std::snprintf(text, sizeof text, ": the window holds %zu bytes, too small: the configured boards need %zu (0x%zx)",
                  available, needed, needed);
    *error = path + std::string(text);
    close(fd);
    return false;
  }
  // Only what the boards use is touched, all of it inside the file (no SIGBUS past its end).
  if (!map(fd, needed, path, window, error)) {
    close(fd);
    return false;
  }
  window->fd = fd;
  window->available_bytes = available;
  return true;
}

bool create_window(const char* path, size_t bytes, Window* window, std::string* error) {
  *window = Window{};
  const int fd = open(path, O_RDWR | O_CREAT | O_CLOEXEC, 0600);
  if (fd < 0) {
    *error = std::string(path) + ": cannot create the register window: " + std::strerror(errno);
    return false;
  }
  const size_t length = page_rounded(bytes);
  if (ftruncate(fd, 0) != 0 || ftruncate(fd, static_cast<off_t>(length)) != 0) {
    *error = std::string(path) + ": cannot size the window to " + std::to_string(length) + " bytes: " +
             std::strerror(errno);
    close(fd);
    return false;
  }
  if (!map(fd, length, path, window, error)) {
    close(fd);
    return false;
  }
  window->fd = fd;
  window->available_bytes = length;
  return true;
}

void close_window(Window* window) {
  if (window->base) munmap(const_cast<uint8_t*>(window->base), window->mapped_bytes);
  if (window->fd >= 0) close(window->fd);
  *window = Window{};
}

}  // namespace suture::fpga
