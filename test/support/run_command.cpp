#include "test/support/run_command.h"

#include <sys/wait.h>

#include <array>
#include <cstdio>

namespace suture::test_support {

Invocation run_command(const std::string& shell_command) {
  Invocation r;
  std::FILE* pipe = popen((shell_command + " 2>&1").c_str(), "r");
  if (!pipe) return r;
  std::array<char, 4096> buffer;
  size_t n;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0) r.output.append(buffer.data(), n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

Invocation run_suture(const std::string& arguments) { return run_command(std::string(SUTURE_BINARY) + " " + arguments); }

}  // namespace suture::test_support
