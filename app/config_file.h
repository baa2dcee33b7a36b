// Reading the configuration file: the file I/O and the current directory, which core/ does not
// touch (core/config parses text; docs/ARCHITECTURE.md, layers). Start-up only.
#pragma once

#include "app/run_config.h"

namespace suture {

// A larger file is refused: a real configuration is a few kB, and /dev/zero or a pipe would
// otherwise be read forever (their reported size is 0, so the read itself is bounded).
constexpr size_t kConfigMaxFileBytes = 1024 * 1024;

// Reads and validates the file at `path`. Relative paths inside it resolve against the
// directory of `path` (made absolute with the current directory if `path` is relative).
// Returns true and fills *out on success. On failure returns false, leaves *out untouched and
// appends every error (see kConfigMessagesPerKind) to *errors. `out` and `errors` may be null
// (validate only / discard). Never throws.
bool load_config(const char* path, RunConfig* out, ConfigErrors* errors);

}  // namespace suture
