#include "app/operator_script.h"

#include <cstring>
#include <fstream>
#include <sstream>

namespace suture::app {
namespace {

bool parse_hand(const std::string& word, sim::Hand* hand) {
  if (word == "R") *hand = sim::Hand::kRight;
  else if (word == "L") *hand = sim::Hand::kLeft;
  else return false;
  return true;
}

bool parse_pedal(const std::string& word, sim::Pedal* pedal) {
  for (int p = 0; p < static_cast<int>(sim::Pedal::kCount); ++p) {
    if (word == sim::pedal_name(static_cast<sim::Pedal>(p))) {
      *pedal = static_cast<sim::Pedal>(p);
      return true;
    }
  }
  return false;
}

}  // namespace

bool load_operator_script(const char* path, sim::ScriptedOperator& op, const Pose handle_start[sim::kHandCount],
                          std::string* error) {
  std::ifstream file(path);
  if (!file) {
    *error = std::string(path) + ": cannot read the operator script";
    return false;
  }
  std::string line;
  int number = 0;
  while (std::getline(file, line)) {
    ++number;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    std::istringstream words(line);
    double t = 0.0;
    std::string action;
    if (!(words >> t)) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      *error = std::string(path) + ":" + std::to_string(number) + ": expected '<seconds> <action> ...'";
      return false;
    }
    auto fail = [&](const std::string& what) {
      *error = std::string(path) + ":" + std::to_string(number) + ": " + what;
      return false;
    };
    if (!(words >> action)) return fail("no action after the time");
    if (!(t >= 0.0) || t > 1e6) return fail("time must be >= 0 s");
    const int64_t at = static_cast<int64_t>(t * 1e9 + 0.5);
    std::string a1;
    sim::Hand hand = sim::Hand::kRight;
    sim::Pedal pedal = sim::Pedal::kCoag;
    bool scheduled = false;
    if (action == "press" || action == "release") {
      if (!(words >> a1) || !parse_pedal(a1, &pedal)) {
        return fail("'" + action + "' needs a pedal: coag, clutch, camera, camera-, camera+ or bicoag");
      }
      scheduled = action == "press" ? op.press(pedal, at) : op.release(pedal, at);
    } else if (action == "gripper") {
      double angle = 0.0;
      if (!(words >> a1) || !parse_hand(a1, &hand) || !(words >> angle)) return fail("'gripper' needs R|L and an angle in rad");
      scheduled = op.set_gripper(hand, angle, at);
    } else if (action == "grab" || action == "let-go") {
      if (!(words >> a1) || !parse_hand(a1, &hand)) return fail("'" + action + "' needs R or L");
      scheduled = action == "grab" ? op.grab_handle(hand, sim::HandImpedance(), at) : op.release_handle(hand, at);
    } else if (action == "move") {
      double d[3], duration = 0.0;
      if (!(words >> a1) || !parse_hand(a1, &hand) || !(words >> d[0] >> d[1] >> d[2] >> duration) || !(duration > 0.0)) {
        return fail("'move' needs R|L, dx dy dz in m and a duration > 0 s");
      }
      Pose target = handle_start[static_cast<int>(hand)];
      target.p += Vec3(d[0], d[1], d[2]);
      scheduled = op.move_hand_to(hand, target, duration, at);
    } else if (action == "present") {
      int present = 0;
      if (!(words >> present) || (present != 0 && present != 1)) return fail("'present' needs 0 or 1");
      scheduled = op.set_present(present == 1, at);
    } else {
      return fail("unknown action '" + action + "' (press, release, gripper, grab, let-go, move, present)");
    }
    std::string extra;
    if (words >> extra) return fail("unexpected '" + extra + "' after the action");
    if (!scheduled) return fail("the operator's queue is full (1024 actions)");
  }
  return true;
}

}  // namespace suture::app
