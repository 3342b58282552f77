// libFuzzer target `clock_samples`: both readers of a node's clock_samples.csv on arbitrary
// bytes - the node's own (client/clocksync/clock_sync_client.cpp ParseClockSamplesCsv,
// Result) and the processor's (processing/timing/frame_sets.cpp ParseClockSamplesCsv,
// throws processing::InputError) - and the contract between writer and readers: whatever
// the node reads back it writes again identically (FormatClockSamplesCsv), and the
// processor reads what the node writes, to the same timestamps.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "client/clocksync/clock_sync_client.h"
#include "processing/io/input_error.h"
#include "processing/timing/frame_sets.h"

namespace {

void Require(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "clock_samples: %s\n", what);
    std::abort();
  }
}

bool Sub(std::int64_t a, std::int64_t b, std::int64_t& out) { return !__builtin_sub_overflow(a, b, &out); }

// A node writes rtt and offset of real exchanges; only such exchanges are written back
// (their differences fit in int64 ns) and sequence numbers fit in int64.
bool Writable(const swimcap::clocksync::RawExchange& e) {
  std::int64_t a = 0, b = 0, r = 0, x = 0, y = 0, s = 0;
  const auto& p = e.sample;
  if (e.sequence > INT64_MAX || e.burst > INT64_MAX) return false;
  if (!Sub(p.t4.ns(), p.t1.ns(), a) || !Sub(p.t3.ns(), p.t2.ns(), b) || !Sub(a, b, r)) return false;
  if (!Sub(p.t2.ns(), p.t1.ns(), x) || !Sub(p.t3.ns(), p.t4.ns(), y) || __builtin_add_overflow(x, y, &s)) return false;
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace swimcap;
  const std::string text(reinterpret_cast<const char*>(data), size);

  try {
    (void)processing::timing::ParseClockSamplesCsv(text, "fuzz/clock_samples.csv");
  } catch (const processing::InputError& e) {
    Require(std::string(e.what()).find("fuzz/clock_samples.csv") != std::string::npos,
            "processing reader: error does not name the file");
  }

  auto node = clocksync::ParseClockSamplesCsv(text, "fuzz/clock_samples.csv");
  if (!node.ok()) {
    Require(node.error().message.find("fuzz/clock_samples.csv") != std::string::npos,
            "node reader: error does not name the file");
    return 0;
  }
  std::vector<clocksync::RawExchange> kept;
  for (const auto& e : *node) {
    if (Writable(e)) kept.push_back(e);
  }
  const std::string written = clocksync::FormatClockSamplesCsv(kept);
  auto again = clocksync::ParseClockSamplesCsv(written, "written");
  Require(again.ok(), "node reader rejects what the node wrote");
  Require(again->size() == kept.size(), "node round trip: count differs");
  bool plausible = true;
  for (std::size_t i = 0; i < kept.size(); ++i) {
    const auto &a = kept[i], &b = (*again)[i];
    Require(a.sequence == b.sequence && a.burst == b.burst && a.burst_best == b.burst_best &&
                a.sample.t1 == b.sample.t1 && a.sample.t2 == b.sample.t2 && a.sample.t3 == b.sample.t3 &&
                a.sample.t4 == b.sample.t4,
            "node round trip: an exchange differs");
    plausible = plausible && a.sample.Plausible();
  }
  // The processor refuses implausible exchanges (t1 > t4 or t2 > t3) by design; a file of
  // plausible ones it must read to the same timestamps.
  if (!plausible) return 0;
  std::vector<clock::SyncSample> samples;
  try {
    samples = processing::timing::ParseClockSamplesCsv(written, "written");
  } catch (const processing::InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    Require(false, "processing reader rejects a file the node wrote");
  }
  Require(samples.size() == kept.size(), "processing reader: count differs from the node's file");
  for (std::size_t i = 0; i < kept.size(); ++i) {
    Require(samples[i].t1 == kept[i].sample.t1 && samples[i].t2 == kept[i].sample.t2 &&
                samples[i].t3 == kept[i].sample.t3 && samples[i].t4 == kept[i].sample.t4,
            "processing reader: timestamps differ from the node's file");
  }
  return 0;
}
