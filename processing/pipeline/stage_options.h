// Internal to processing/pipeline: how pipeline.toml and the take become the options of
// the stage APIs the steps call (processing/<stage>/*_stage.h). Separate from
// pipeline_internal.h so that only the steps and their tests see the stage libraries.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "capture/camera.h"
#include "common/camera.h"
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

/// True if the segment stage segments a camera recorded with `order` field-native:
/// [segment] field_native and an interlaced recording.
bool SegmentsFieldNative(const StageContext& ctx, capture::FieldOrder order);

/// The segment stage for one camera: [segment] options and the camera's mode, background
/// from the empty take's camera `empty`, pictures: the fields at half height when
/// SegmentsFieldNative, else [fields] pictures (bobbed fields, or frames for weave and
/// progressive cameras); a selection of the pictures the frame sets of `sets` in the
/// context's range use (picture -> sets), masks named by frame set. `order`: the field
/// order of the camera's recording.
segment::SegmentStageOptions SegmentStageOptionsFor(const StageContext& ctx, const TakeCamera& camera,
                                                    const TakeCamera& empty, capture::FieldOrder order,
                                                    const FrameSetTable& sets);

/// The field a camera's mask of a frame set holds (the hull's field table, segment/
/// fields.csv): top or bottom for a field-native camera's field, kFrame for full-frame
/// masks (progressive, bobbed or woven pictures, and a set without a field of the camera).
Field MaskField(const timing::FieldRef& ref, capture::FieldOrder order, bool field_native);

/// A mask holding one field's rows (MaskField top/bottom, half height) spread back over
/// the frame's `height` rows (each frame row takes its field row's value, the other
/// field's rows the nearest field row), for drawing on full-height pictures.
cv::Mat FieldMaskToFrame(const cv::Mat& mask, Field field, int height);

/// The hull stage's options from [hull] and the take: every [hull] key, the rig, the
/// segment stage's masks, the frame range; rig cameras the take lacks are left out.
/// Throws OptionsError naming the key.
hull::HullStageOptions HullStageOptionsFor(const StageContext& ctx);

}  // namespace swimcap::processing::pipeline
