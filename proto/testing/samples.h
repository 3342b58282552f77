// Valid sample messages for tests and fuzz seeds: one of every Envelope message type,
// filled the way the daemons fill them. Each passes ValidateEnvelope(); tests mutate one
// field at a time to check a rule.
#pragma once

#include <cstdint>
#include <vector>

#include "proto/datagram.h"
#include "proto/swimcap.pb.h"

namespace swimcap::proto::testing {

Hello SampleHello();
NodeConfig SampleNodeConfig();
StatusReport SampleStatusReport();
TakeCommand SampleTakeCommand(TakeCommand::Action action);
TakeAck SampleTakeAck();
PreviewReply SamplePreviewReply();
Trigger SampleTrigger();

/// One Envelope per message type (and per TakeCommand action), all valid.
std::vector<Envelope> SampleEnvelopes();

/// One SignedPayload body of each kind (trigger, clock-sync request and reply), with
/// sender, sequence and send time left for a DatagramSigner to fill.
std::vector<SignedPayload> SamplePayloadBodies();

/// The fixed key the datagram fuzz target and its seeds are signed with (test-only; a
/// real deployment loads its key from the node config).
inline constexpr std::uint32_t kFuzzKeyId = 1;
std::vector<std::uint8_t> FuzzKey();
Keyring FuzzKeyring();

}  // namespace swimcap::proto::testing
