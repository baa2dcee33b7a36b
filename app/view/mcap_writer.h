// A small MCAP writer (https://mcap.dev/spec, version 0): header, schemas, channels, messages,
// data end, then a summary section (the schemas and channels again and the statistics) and the
// footer. Unchunked and uncompressed: readers (Foxglove, PyPI's `mcap`) read it linearly; the
// format is a few record types of little-endian fields, so no library is needed to write it.
// CRCs are written as 0, which the spec defines as "not computed".
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

namespace suture::app::view {

class McapWriter {
 public:
  ~McapWriter();
  // false with *error ("cannot write PATH: reason").
  bool open(const std::string& path, const std::string& profile, std::string* error);
  uint16_t add_schema(const std::string& name, const std::string& encoding, const std::string& data);
  uint16_t add_channel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding);
  void write_message(uint16_t channel_id, uint64_t log_time_ns, uint64_t publish_time_ns, const std::string& data);
  // Writes the summary and the footer; false with *error when a write failed on the way.
  bool close(std::string* error);
  uint64_t messages() const { return message_count_; }

 private:
  struct Schema { uint16_t id; std::string name, encoding, data; };
  struct Channel { uint16_t id, schema_id; std::string topic, encoding; };
  void record(uint8_t opcode, const std::string& body);
  static std::string schema_body(const Schema& s);
  static std::string channel_body(const Channel& c);

  std::FILE* file_ = nullptr;
  std::string path_;
  uint64_t offset_ = 0;
  bool failed_ = false;
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::map<uint16_t, uint64_t> per_channel_;
  std::map<uint16_t, uint32_t> sequence_;
  uint64_t message_count_ = 0;
  uint64_t first_time_ = 0, last_time_ = 0;
};

}  // namespace suture::app::view
