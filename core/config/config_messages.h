// The configuration's messages: how a key's expectation, a found value and a position in the
// file are worded ("a number in [50, 5000] Hz", "got string \"yes\"", "run.json:3:7"). Shared by
// the parser, the Markdown generator and the file loader. Start-up only (allocates).
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <string>
#include <vector>

#include "core/config/config_table.h"

namespace suture::config_text {

std::string format_number(double x);
// RFC 6901 escaping of one reference token.
std::string escape_token(const std::string& key);
std::string quoted(const char* s);
// " in [min, max] unit", " >= min unit", ...; "" when unbounded.
std::string range_text(double min, double max, const char* unit);
// What a key expects, for messages: "a number in [50, 5000] Hz".
std::string expectation(const ConfigKey& k);
// What was found instead, for messages: "got string \"yes\"".
std::string got(const nlohmann::json& v);
// The 1-based line and column of the byte at `offset` (0-based) of `text`.
void line_column(const char* text, size_t offset, size_t* line, size_t* column);
// nlohmann's "[json.exception.parse_error.101] parse error at line 1, column 5: syntax error
// while parsing ..." without its prefix and position (we print our own).
std::string strip_nlohmann_prefix(const std::string& what);
// "a, b, c".
std::string join(const std::vector<std::string>& names);

}  // namespace suture::config_text
