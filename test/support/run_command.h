// Runs a shell command as a user would and keeps what it printed (stdout and stderr together)
// and its exit code: for tests of the `suture` program and the host tools.
#pragma once

#include <string>

namespace suture::test_support {

struct Invocation {
  int exit_code = -1;   // -1 when it did not exit normally
  std::string output;   // stdout and stderr
};

Invocation run_command(const std::string& shell_command);

// `suture ARGUMENTS` (the binary this build made).
Invocation run_suture(const std::string& arguments);

}  // namespace suture::test_support
