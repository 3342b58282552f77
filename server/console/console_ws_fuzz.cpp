// libFuzzer target `console_ws`: the operator console's WebSocket input — client frames
// (masking, opcodes, fragmentation, control frames, lengths in all three encodings,
// close codes, UTF-8 of text frames) through Boost.Beast's server-side frame parser set up
// as console_server.cpp sets it up (server role, read_message_max =
// ConsoleOptions::max_ws_message_bytes), then each complete message through the JSON
// parse the console applies to it. The upgrade request is a fixed valid one; the fuzz
// input is everything the browser side sends after it. Nothing may crash, hang or grow
// without bound; a message longer than the limit must never be delivered.
// Seeds: tests/fuzz/corpus/console_ws/ (masked ping/state frames, binary, fragmented,
// oversized, close, unmasked).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/beast/_experimental/test/stream.hpp>
#include <boost/beast/core/buffers_to_string.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>

#include "server/console/console_api.h"

namespace beast = boost::beast;
namespace websocket = beast::websocket;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::size_t kMaxMessage = swimcap::console::ConsoleOptions{}.max_ws_message_bytes;
  boost::asio::io_context ioc;
  websocket::stream<beast::test::stream> ws(ioc);
  beast::test::stream browser(ioc);  // receives what the server writes (101, pongs, close)
  ws.next_layer().connect(browser);
  ws.read_message_max(kMaxMessage);
  ws.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
  ws.next_layer().append(beast::string_view(reinterpret_cast<const char*>(data), size));
  ws.next_layer().close_remote();  // end of input = the browser went away

  beast::http::request<beast::http::string_body> upgrade{beast::http::verb::get, "/ws", 11};
  upgrade.set(beast::http::field::host, "127.0.0.1:8080");
  upgrade.set(beast::http::field::upgrade, "websocket");
  upgrade.set(beast::http::field::connection, "Upgrade");
  upgrade.set(beast::http::field::sec_websocket_key, "dGhlIHNhbXBsZSBub25jZQ==");
  upgrade.set(beast::http::field::sec_websocket_version, "13");
  upgrade.set(beast::http::field::origin, "http://127.0.0.1:8080");
  beast::error_code ec;
  ws.accept(upgrade, ec);
  if (ec) std::abort();  // a valid upgrade must be accepted

  beast::flat_buffer buffer;
  for (int messages = 0; messages < 64; ++messages) {
    ws.read(buffer, ec);
    if (ec) break;  // closed, protocol error, too big, end of input
    if (buffer.size() > kMaxMessage) std::abort();
    const std::string text = beast::buffers_to_string(buffer.data());
    buffer.consume(buffer.size());
    const nlohmann::json msg = ws.got_text() ? nlohmann::json::parse(text, nullptr, false) : nlohmann::json();
    if (msg.is_object() && msg.contains("type") && msg["type"].is_string()) (void)msg["type"].get<std::string>();
  }
  return 0;
}
