#pragma once
// The live viewer (--serve [HOST:]PORT): a web page served by cpp-httplib that shows the render
// converging, and an API to change the view and the settings. The viewer keeps the command line it
// was started with and adds its own options after it (the last of a repeated flag wins); every
// render's settings come from parse_cli over exactly those arguments. That list, less the viewer's
// own flags and the outputs, is the command the API reports, so `build/pathtracer COMMAND -f X.png`
// writes the PNG the viewer shows. README.md documents the API.
#include "app/cli.hpp"

#include <atomic>
#include <string>
#include <vector>

namespace pt {

/// Serves until `stop` is set (SIGINT, SIGTERM); returns the exit status. `args` is the command
/// line without the program's name; `cli` its parse.
int serve(const std::vector<std::string>& args, const CliResult& cli, const std::atomic<bool>& stop);

/// [HOST:]PORT into host and port (HOST 127.0.0.1 when none is given); throws InputError naming
/// --serve on anything else.
void parse_serve_address(const std::string& text, std::string& host, int& port);

/// A random 128-bit token in hex, from the system's entropy source.
std::string make_token();

}  // namespace pt
