// swimcapctl: the operator's shell client of swimcap-server's control channel.
//   swimcapctl [--server 127.0.0.1] [--port 7703] --token-file F status|takes|start NAME|stop|abort|preview CAM -o f.jpg
#include <cstdio>
#include <fstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "server/control_channel.h"

namespace {

std::string DecodeBase64(const std::string& in) {
  std::string out;
  int val = 0, bits = -8;
  for (unsigned char c : in) {
    int d;
    if (c >= 'A' && c <= 'Z') d = c - 'A';
    else if (c >= 'a' && c <= 'z') d = c - 'a' + 26;
    else if (c >= '0' && c <= '9') d = c - '0' + 52;
    else if (c == '+') d = 62;
    else if (c == '/') d = 63;
    else break;
    val = (val << 6) + d;
    bits += 6;
    if (bits >= 0) {
      out.push_back(static_cast<char>((val >> bits) & 0xFF));
      bits -= 8;
    }
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace swimcap;
  CLI::App app{"swimcapctl: control a swimcap-server session"};
  std::string host = "127.0.0.1", token, token_file;
  int port = 7703;
  bool json_out = false;
  app.add_option("--server", host, "server control address");
  app.add_option("--port", port, "server control port");
  app.add_option("--token", token, "control token");
  app.add_option("--token-file", token_file, "file holding the control token");
  app.add_flag("--json", json_out, "print the raw JSON reply");
  app.require_subcommand(1);
  app.fallthrough();  // global options (--json, --token-file) may follow the subcommand
  auto* status = app.add_subcommand("status", "nodes, clocks, take state");
  auto* takes = app.add_subcommand("takes", "takes of this session");
  std::string name;
  bool immediate = false;
  int lead_ms = -1;
  auto* start = app.add_subcommand("start", "arm and start a take (scheduled T0 = now + lead)");
  start->add_option("name", name, "take name")->required();
  start->add_flag("--immediate", immediate, "old behaviour: start on receipt, no schedule");
  start->add_option("--lead-ms", lead_ms, "lead before T0");
  auto* stop = app.add_subcommand("stop", "stop the take (T1 = now + lead)");
  stop->add_option("--lead-ms", lead_ms, "lead before T1");
  auto* abort = app.add_subcommand("abort", "abort the take");
  std::string camera, out_file;
  auto* preview = app.add_subcommand("preview", "save a JPEG thumbnail of a camera");
  preview->add_option("camera", camera, "camera id, or node/camera")->required();
  preview->add_option("-o,--output", out_file, "JPEG file to write")->required();
  CLI11_PARSE(app, argc, argv);

  if (!token_file.empty()) {
    std::ifstream in(token_file);
    if (!in || !std::getline(in, token)) {
      std::fprintf(stderr, "swimcapctl: cannot read --token-file %s\n", token_file.c_str());
      return 2;
    }
  }
  nlohmann::json request = {{"token", token}};
  Duration timeout = Seconds(5);
  if (*status) request["command"] = "status";
  if (*takes) request["command"] = "takes";
  if (*abort) request["command"] = "abort";
  if (*start) {
    request["command"] = "start";
    request["name"] = name;
    request["immediate"] = immediate;
    if (lead_ms >= 0) request["lead_ms"] = lead_ms;
    timeout = Seconds(15);
  }
  if (*stop) {
    request["command"] = "stop";
    if (lead_ms >= 0) request["lead_ms"] = lead_ms;
    timeout = Seconds(30);
  }
  if (*preview) {
    request["command"] = "preview";
    request["camera"] = camera;
  }
  auto reply = server::ControlRequest(host, static_cast<std::uint16_t>(port), request, timeout);
  if (!reply) {
    std::fprintf(stderr, "swimcapctl: %s\n", reply.error().ToString().c_str());
    return 1;
  }
  const auto& r = *reply;
  if (!r.value("ok", false)) {
    std::fprintf(stderr, "swimcapctl: %s: %s\n", r["error"].value("code", "?").c_str(),
                 r["error"].value("message", "?").c_str());
    return 1;
  }
  if (*preview) {
    const std::string jpeg = DecodeBase64(r.value("jpeg_base64", ""));
    std::ofstream out(out_file, std::ios::binary);
    out.write(jpeg.data(), static_cast<std::streamsize>(jpeg.size()));
    if (!out) {
      std::fprintf(stderr, "swimcapctl: cannot write %s\n", out_file.c_str());
      return 1;
    }
    std::printf("%s: %ux%u, %zu bytes -> %s\n", r.value("camera", "").c_str(), r.value("width", 0u),
                r.value("height", 0u), jpeg.size(), out_file.c_str());
    return 0;
  }
  if (json_out || !*status) {
    std::printf("%s\n", r.dump(2).c_str());
    return 0;
  }
  std::printf("session %s  state %s\n", r.value("session", "").c_str(), r.value("state", "").c_str());
  for (const auto& n : r["nodes"]) {
    std::printf("  %-12s %-9s %-10s offset %+.3f ms +- %.1f us  written %llu dropped %llu\n",
                n.value("node", "").c_str(), n.value("connected", false) ? "connected" : "gone",
                n.value("state", "-").c_str(), n.value("clock_offset_ns", 0LL) * 1e-6,
                n.value("clock_uncertainty_ns", 0LL) * 1e-3,
                static_cast<unsigned long long>(n.value("frames_written", 0ULL)),
                static_cast<unsigned long long>(n.value("frames_dropped", 0ULL)));
  }
  return 0;
}
