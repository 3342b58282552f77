// Valid sample messages for tests and fuzz seeds: one of every Envelope message type,
// filled the way the daemons fill them. Each passes ValidateEnvelope(); tests mutate one
// field at a time to check a rule.
#pragma once

#include <vector>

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

}  // namespace swimcap::proto::testing
