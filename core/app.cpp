#include "core/app.hpp"

#include <csignal>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>

#include "core/error.hpp"
#include "core/log.hpp"

namespace celeris::app {

std::string Args::option(const std::string& name, const std::string& fallback) const {
  for (size_t i = 0; i < extra.size(); ++i) {
    if (extra[i].rfind(name + "=", 0) == 0) return extra[i].substr(name.size() + 1);
    if (extra[i] == name && i + 1 < extra.size()) return extra[i + 1];
  }
  return fallback;
}

bool Args::flag(const std::string& name) const {
  for (const auto& e : extra) {
    if (e == name) return true;
  }
  return false;
}

Args parse(int argc, char** argv, const std::string& usage) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&](const char* what) -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s: %s needs a value\n%s", argv[0], what, usage.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (arg == "-h" || arg == "--help") {
      std::fputs(usage.c_str(), stdout);
      std::exit(0);
    } else if (arg == "--scene") {
      a.scene_file = value("--scene");
    } else if (arg == "--out") {
      a.out_dir = value("--out");
    } else if (arg == "--set") {
      a.overrides.push_back(value("--set"));
    } else {
      a.extra.push_back(arg);
    }
  }
  if (a.scene_file.empty()) {
    std::fprintf(stderr, "%s: --scene FILE is required\n%s", argv[0], usage.c_str());
    std::exit(2);
  }
  return a;
}

std::string summaryPath(const Args& args, const std::string& participant) {
  std::filesystem::create_directories(std::filesystem::path(args.out_dir) / "log");
  return (std::filesystem::path(args.out_dir) / "log" / (participant + ".summary.json")).string();
}

int main(const std::string& participant, int argc, char** argv, const std::string& usage,
         const std::function<int(const scene::Scene&, const Args&)>& body) {
  const Args args = parse(argc, argv, usage);
  const std::string exe = "celeris-" + participant;
  // A peer or reader gone is EPIPE, never a signal: the coupler's and the solvers' writes to a
  // closed pipe (the direct channel, docs/protocol.md §8; a log) fail instead of killing the
  // process, and the channel's writes need no signal mask around each (adapters/src/link.cpp)
  std::signal(SIGPIPE, SIG_IGN);
  try {
    const scene::Scene s = scene::load(args.scene_file, args.overrides);
    return body(s, args);
  } catch (const SceneError& e) {
    std::fprintf(stderr, "%s: %s\n", exe.c_str(), e.what());
    return 2;
  } catch (const InputError& e) {
    std::fprintf(stderr, "%s: %s\n", exe.c_str(), e.what());
    return 2;
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: %s\n", exe.c_str(), e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: unexpected error: %s\n", exe.c_str(), e.what());
    return 1;
  }
}

}  // namespace celeris::app
