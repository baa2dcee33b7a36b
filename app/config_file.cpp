// Reading the configuration file (config_file.h).
#include "app/config_file.h"
#include "app/run_config.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include "core/config/config_messages.h"

namespace suture {

bool load_config(const char* path, RunConfig* out, ConfigErrors* errors) {
  try {
    if (!path || !*path) {
      if (errors) errors->add("<config>: no configuration file given");
      return false;
    }
    FILE* f = fopen(path, "rb");
    if (!f) {
      if (errors) errors->add(std::string(path) + ": cannot open: " + strerror(errno));
      return false;
    }
    // One byte past the cap tells "too large" from "exactly the cap".
    std::string text(kConfigMaxFileBytes + 1, '\0');
    size_t length = 0;
    size_t n;
    while (length < text.size() && (n = fread(&text[length], 1, text.size() - length, f)) > 0) {
      length += n;
    }
    bool read_error = ferror(f) != 0;
    int saved_errno = errno;
    fclose(f);
    if (read_error) {
      if (errors) errors->add(std::string(path) + ": cannot read: " + strerror(saved_errno));
      return false;
    }
    if (length > kConfigMaxFileBytes) {
      if (errors) {
        errors->add(std::string(path) + ": file is larger than the limit of " +
                    std::to_string(kConfigMaxFileBytes) + " bytes (1 MiB); not a configuration");
      }
      return false;
    }
    text.resize(length);
    if (text.find('\0') != std::string::npos) {
      size_t line = 0, column = 0;
      config_text::line_column(text.c_str(), text.size(), &line, &column);  // up to the NUL
      if (errors) {
        errors->add(std::string(path) + ":" + std::to_string(line) + ":" + std::to_string(column) +
                    ": JSON syntax error: NUL byte in the file");
      }
      return false;
    }

    // The directory of the file, absolute.
    std::string p = path;
    size_t slash = p.rfind('/');
    std::string dir = slash == std::string::npos ? "" : (slash == 0 ? "/" : p.substr(0, slash));
    if (dir.empty() || dir[0] != '/') {
      char cwd[4096];
      if (getcwd(cwd, sizeof cwd)) {
        dir = dir.empty() ? std::string(cwd) : std::string(cwd) + "/" + dir;
      } else if (dir.empty()) {
        dir = ".";
      }
    }
    return parse_config_text(text.c_str(), path, dir.c_str(), out, errors);
  } catch (const std::exception& e) {
    try {
      if (errors) errors->add(std::string(path ? path : "<config>") + ": internal error: " + e.what());
    } catch (...) {
    }
  } catch (...) {
  }
  return false;
}

}  // namespace suture
