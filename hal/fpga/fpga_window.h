// The register window as memory: a UIO device, a file or a POSIX shared-memory object (a file
// under /dev/shm) mapped with mmap(MAP_SHARED). Start-up only; the mapping is then plain memory
// read and written through hal/fpga/fpga_registers.h.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace suture::fpga {

struct Window {
  int fd = -1;
  volatile uint8_t* base = nullptr;
  size_t mapped_bytes = 0;     // what this process mapped
  size_t available_bytes = 0;  // what the device or file holds
};

// Maps `needed` bytes of an existing window. Its size is the file's, or for a UIO device
// (a character device /dev/uioN) that of /sys/class/uio/uioN/maps/map0/size. false with one
// line in *error: cannot open, cannot size, too small (saying how many bytes are there and
// needed), cannot map.
bool open_window(const char* path, size_t needed, Window* window, std::string* error);

// The emulator's side: creates (or truncates) a file of `bytes` zero bytes and maps all of it.
bool create_window(const char* path, size_t bytes, Window* window, std::string* error);

void close_window(Window* window);

}  // namespace suture::fpga
