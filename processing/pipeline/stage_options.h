// Internal to processing/pipeline: how pipeline.toml and the take become the options of
// the stage APIs the steps call (processing/<stage>/*_stage.h). Separate from
// pipeline_internal.h so that only the steps and their tests see the stage libraries.
#pragma once

#include <cstdint>
#include <vector>

#include "processing/deinterlace/deinterlace_stage.h"
#include "processing/hull/hull_stage.h"
#include "processing/pipeline/pipeline_internal.h"
#include "processing/segment/segment_stage.h"
#include "processing/timing/timing_stage.h"

namespace swimcap::processing::pipeline {

/// [timing] as the timing library's options (also what field times elsewhere are made with).
timing::TimingOptions TimingOptionsFor(const StageContext& ctx);
/// The timing stage over the take's cameras (read per node folder, renamed to their rig
/// names, in rig order) with the [timing] window, into the stage folder.
timing::TimingStageOptions TimingStageOptionsFor(const StageContext& ctx);

/// Picture number of a frame set's field of a camera, as the deinterlace and segment stages
/// name pictures: 2 x frame + field when the camera's fields are separated, else the frame.
std::int64_t PictureNumber(const timing::FieldRef& ref, bool fields_separated);

/// The deinterlace stage for one camera of the take: [fields] mode and filter, output under
/// the rig name, the given pictures only.
deinterlace::DeinterlaceStageOptions DeinterlaceStageOptionsFor(const StageContext& ctx, const TakeCamera& camera,
                                                               std::set<std::int64_t> pictures);

/// The segment stage for one camera: [segment] options and the camera's mode, background
/// from the empty take's camera `empty`, [fields] pictures (bobbed fields, or frames for
/// weave and progressive cameras), and a selection of the pictures the frame sets of
/// `sets` in the context's range use (picture -> sets), masks named by frame set.
/// `interlaced`: the camera's recording is.
segment::SegmentStageOptions SegmentStageOptionsFor(const StageContext& ctx, const TakeCamera& camera,
                                                    const TakeCamera& empty, bool interlaced,
                                                    const FrameSetTable& sets);

/// The hull stage's options from [hull] and the take: every [hull] key, the rig, the
/// segment stage's masks, the frame range; rig cameras the take lacks are left out.
/// Throws OptionsError naming the key.
hull::HullStageOptions HullStageOptionsFor(const StageContext& ctx);

}  // namespace swimcap::processing::pipeline
