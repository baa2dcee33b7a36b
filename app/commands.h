// The subcommands of the `suture` program. Each returns the process exit code.
#pragma once

namespace suture::app {

int model_command(int argc, char** argv);
int demo_command(int argc, char** argv);
int fsm_command(int argc, char** argv);
int study_command(int argc, char** argv);
int run_command(int argc, char** argv);
int master_command(int argc, char** argv);
int slave_command(int argc, char** argv);
int replay_command(int argc, char** argv);
int world_command(int argc, char** argv);
int identify_command(int argc, char** argv);
int keygen_command(int argc, char** argv);
int config_command(int argc, char** argv);
int rt_check_command(int argc, char** argv);
int view_command(int argc, char** argv);    // app/view/cmd_view.cpp
int export_command(int argc, char** argv);  // app/view/cmd_export.cpp

}  // namespace suture::app
