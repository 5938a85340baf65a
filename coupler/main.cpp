// celeris-coupler: the coupling daemon. Started by the launcher for a scene with coupling:.
//   celeris-coupler --scene FILE --out DIR [--set k=v] --endpoint ipc://DIR/coupler.sock
#include "core/app.hpp"
#include "coupler/daemon.hpp"

int main(int argc, char** argv) {
  static const std::string usage =
      "usage: celeris-coupler --scene FILE [--out DIR] [--set key.path=value ...] "
      "[--endpoint ENDPOINT]\n"
      "The coupling daemon: couples celeris-euler and celeris-lagrange (or any participant that\n"
      "links libceleris_adapter) by the scene's coupling method and scheme. ENDPOINT defaults to\n"
      "ipc://DIR/coupler.sock; see docs/protocol.md.\n";
  return celeris::app::main("coupler", argc, argv, usage,
                            [](const celeris::scene::Scene& s, const celeris::app::Args& a) {
                              return celeris::coupler::runDaemon(s, a);
                            });
}
