// `suture fsm --table`: the password state machine's table, as docs/state_machine.md holds it.
#include <cstdio>
#include <cstring>

#include "app/commands.h"
#include "core/fsm/password_fsm.h"

namespace suture::app {

int fsm_command(int argc, char** argv) {
  if (argc == 2 && !std::strcmp(argv[1], "--table")) {
    print_fsm_table_markdown(stdout);
    return 0;
  }
  if (argc == 2 && !std::strcmp(argv[1], "--instructions")) {
    for (int s = 0; s < static_cast<int>(FsmState::kCount); ++s) {
      std::printf("| %s | %s |\n", fsm_state_name(static_cast<FsmState>(s)), fsm_instruction(static_cast<FsmState>(s)));
    }
    return 0;
  }
  std::fprintf(argc > 1 && !std::strcmp(argv[1], "--help") ? stdout : stderr,
               "usage: suture fsm --table | --instructions\n"
               "  --table         the transition table as Markdown\n"
               "  --instructions  the operator instruction of each state\n");
  return argc > 1 && !std::strcmp(argv[1], "--help") ? 0 : 2;
}

}  // namespace suture::app
