// What the tests that run `suture` as separate processes over real udpm share
// (test_lcm_processes, the attack suites): a private temporary folder, an LCM URL on a port of
// this process's own, whether udpm works here (made to work when root), polling, and the child
// process itself (SUTURE_BINARY with its output in a file).
#pragma once

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "hal/monotonic_clock.h"
#include "msgs/lcm_bus.h"

namespace suture::test_support {

// One folder per test binary, made on first use (`prefix` names it: /tmp/<prefix>_XXXXXX).
inline std::string temp_dir(const char* prefix) {
  static std::string dir;
  if (dir.empty()) {
    std::string pattern = std::string("/tmp/") + prefix + "_XXXXXX";
    dir = mkdtemp(pattern.data());
  }
  return dir;
}

// A udpm URL on a port derived from this process's pid; binaries that run at the same time pass
// different `stride`s so their ports do not meet.
inline std::string multicast_test_url(int offset, int stride) {
  const int port = 20000 + (static_cast<int>(getpid()) * stride + offset) % 30000;
  return "udpm://239.255.76.67:" + std::to_string(port) + "?ttl=0";
}

// "" when udpm works here (after adding the loopback multicast route when root), else why not.
inline std::string udpm_unavailable(const std::string& url) {
  if (msgs::check_lcm_url(url.c_str(), 500).ok) return "";
  if (geteuid() == 0) {
    (void)std::system("ip link set lo multicast on >/dev/null 2>&1; ip route add 224.0.0.0/4 dev lo >/dev/null 2>&1");
    if (msgs::check_lcm_url(url.c_str(), 1000).ok) return "";
    return "udpm self-test fails on " + url + " even after adding the loopback multicast route";
  }
  return "udpm self-test fails on " + url + " and this is not root, so the loopback multicast route "
         "(ip route add 224.0.0.0/4 dev lo) cannot be added; see docs/lcm.md";
}

// Polls `done` every 10 ms for up to timeout_s.
inline bool wait_until(const std::function<bool()>& done, double timeout_s) {
  const double end = monotonic_now_s() + timeout_s;
  while (monotonic_now_s() < end) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return done();
}

inline void sleep_s(double s) { std::this_thread::sleep_for(std::chrono::microseconds(static_cast<int64_t>(s * 1e6))); }

// `suture <args>` as a child, stdout and stderr to out_path; killed when this goes out of scope.
struct Child {
  pid_t pid = -1;
  std::string output;
  bool start(const std::vector<std::string>& args, const std::string& out_path) {
    output = out_path;
    pid = fork();
    if (pid == 0) {
      FILE* f = std::freopen(out_path.c_str(), "w", stdout);
      (void)f;
      dup2(fileno(stdout), 2);
      std::vector<char*> argv;
      argv.push_back(const_cast<char*>(SUTURE_BINARY));
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(SUTURE_BINARY, argv.data());
      _exit(127);
    }
    return pid > 0;
  }
  void signal(int sig) const {
    if (pid > 0) kill(pid, sig);
  }
  bool alive() const { return pid > 0 && waitpid(pid, nullptr, WNOHANG) == 0; }
  // Waits for the exit; returns the status from waitpid, -1 on timeout (then kills it).
  int wait(double timeout_s) {
    if (pid <= 0) return -1;
    int status = 0;
    const double end = monotonic_now_s() + timeout_s;
    while (monotonic_now_s() < end) {
      if (waitpid(pid, &status, WNOHANG) == pid) {
        pid = -1;
        return status;
      }
      sleep_s(0.01);
    }
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    pid = -1;
    return -1;
  }
  // SIGTERM, then wait as above.
  int stop(double timeout_s) {
    signal(SIGTERM);
    return wait(timeout_s);
  }
  std::string text() const {
    std::ifstream f(output);
    return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  ~Child() {
    if (pid > 0) {
      kill(pid, SIGCONT);  // a stopped (SIGSTOP) child takes the SIGKILL too
      kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
    }
  }
};

}  // namespace suture::test_support
