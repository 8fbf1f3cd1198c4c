// rtms-keygen: makes the UDP link's key file (docs/udp-link.md, docs/deployment.md).

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <string>

#include "rtms/net/auth.hpp"

namespace {

/// The key could not be made (the file exists, a folder or the file cannot be created).
constexpr int kExitFailed = 1;
/// A bad command line.
constexpr int kExitUsage = 2;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "rtms-keygen: writes a new key for the UDP link: 32 random bytes, mode 0600, to PATH. "
      "It never replaces an existing file, and creates missing folders with mode 0700. Copy "
      "the same file to the slave's and the master's PC. Exit code: 0 written, 1 not "
      "written (the file exists, or cannot be created), 2 bad command line. With --token it "
      "writes the live view's token instead: 64 hex digits, mode 0600."};
  std::string path;
  bool token = false;
  app.add_option("PATH", path,
                 "the key file to create (net.key_file of the configs), or with --token the "
                 "token file (telemetry.live.token_file)")
      ->required();
  app.add_flag("--token", token,
               "write a live-view token (text, for ?token= and Authorization: Bearer)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return e.get_exit_code() == 0 ? rc : kExitUsage;
  }
  try {
    if (token)
      rtms::net::create_token_file(path);
    else
      rtms::net::create_key_file(path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rtms-keygen: %s\n", e.what());
    return kExitFailed;
  }
  if (token)
    std::printf("rtms-keygen: wrote a new live-view token to '%s' (mode 0600)\n", path.c_str());
  else
    std::printf("rtms-keygen: wrote a new 32-byte key to '%s' (mode 0600)\n", path.c_str());
  return 0;
}
