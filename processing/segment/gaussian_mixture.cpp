#include "processing/segment/gaussian_mixture.h"

#include <algorithm>
#include <stdexcept>
#include <utility>

namespace swimcap::processing::segment {

namespace {
constexpr int kModeFloats = 5;  // weight, variance, mean[3]
constexpr int kTestFloats = 4;  // mean[3], variance
}  // namespace

PixelMixtures::PixelMixtures(const MixtureParams& params) : p_(params) {
  if (p_.max_modes < 1 || p_.max_modes > 255) throw std::invalid_argument("PixelMixtures: max_modes out of range");
}

void PixelMixtures::Prepare(const cv::Mat& frame, float& alpha) {
  if (frozen_) throw std::logic_error("PixelMixtures: Update() after Freeze()");
  if (frame.type() != CV_8UC3) throw std::invalid_argument("PixelMixtures: frames must be CV_8UC3");
  if (used_.empty() || alpha >= 1.f || frame.size() != size_) {
    if (!used_.empty() && frame.size() != size_) throw std::invalid_argument("PixelMixtures: frame size changed");
    size_ = frame.size();
    model_.assign(static_cast<std::size_t>(size_.area()) * static_cast<std::size_t>(p_.max_modes) * kModeFloats, 0.f);
    used_.assign(static_cast<std::size_t>(size_.area()), 0);
    alpha = std::min(alpha, 1.f);
  }
}

namespace {
// One pixel's learning step (modes `m`, `used` of them) on BGR `px`; true = background.
// The parameters come by value, as locals (writes through `m` would otherwise make the
// compiler reload them from the object after every store).
bool UpdateOnePixel(const MixtureParams p, float* m, std::uint8_t& used, const std::uint8_t* px, float alpha) {
  const int K = p.max_modes;
  const float a = alpha, a1 = 1.f - alpha, prune = -alpha * p.complexity_reduction;
  const float Tb = p.var_threshold, Tg = p.var_threshold_gen, TB = p.background_ratio;
  int n = used;
  const float d0 = px[0], d1 = px[1], d2v = px[2];
  bool background = false, fits = false;
  float total = 0.f;
  int kept = 0;
  for (int k = 0; k < n; ++k) {
    float* mode = m + k * kModeFloats;
    float w = a1 * mode[0] + prune;
    if (!fits) {
      const float var = mode[1];
      const float e0 = mode[2] - d0, e1 = mode[3] - d1, e2 = mode[4] - d2v;
      const float dist2 = e0 * e0 + e1 * e1 + e2 * e2;
      if (total < TB && dist2 < Tb * var) background = true;
      if (dist2 < Tg * var) {
        fits = true;
        w += a;
        const float kk = a / w;
        mode[2] -= kk * e0, mode[3] -= kk * e1, mode[4] -= kk * e2;
        mode[1] = std::clamp(var + kk * (dist2 - var), p.var_min, p.var_max);
        mode[0] = w;
        // Keep the weight order: the updated mode moves up past lighter ones.
        for (int j = k; j > 0 && m[(j - 1) * kModeFloats] <= m[j * kModeFloats]; --j)
          std::swap_ranges(m + (j - 1) * kModeFloats, m + j * kModeFloats, m + j * kModeFloats);
        total += w;
        continue;
      }
    }
    mode[0] = w;
    total += w;
  }
  // Drop modes whose weight fell below the prune level (keeping the order).
  for (int k = 0; k < n; ++k) {
    float* mode = m + k * kModeFloats;
    if (mode[0] < -prune || mode[0] <= 0.f) {
      total -= std::max(mode[0], 0.f);
      continue;
    }
    if (kept != k) std::copy(mode, mode + kModeFloats, m + kept * kModeFloats);
    ++kept;
  }
  n = kept;
  if (n > 0 && total > 0.f) {
    const float inv = 1.f / total;
    for (int k = 0; k < n; ++k) m[k * kModeFloats] *= inv;
  }
  if (!fits) {
    int k = n == K ? K - 1 : n++;
    float* mode = m + k * kModeFloats;
    if (n == 1) {
      mode[0] = 1.f;
    } else {
      mode[0] = a;
      for (int j = 0; j < n - 1; ++j) m[j * kModeFloats] *= a1;
    }
    mode[1] = p.var_init;
    mode[2] = d0, mode[3] = d1, mode[4] = d2v;
    for (int j = k; j > 0 && m[(j - 1) * kModeFloats] <= a; --j)
      std::swap_ranges(m + (j - 1) * kModeFloats, m + j * kModeFloats, m + j * kModeFloats);
  }
  used = static_cast<std::uint8_t>(n);
  return background;
}

}  // namespace

void PixelMixtures::Update(const cv::Mat& frame, float alpha, cv::Mat* mask) {
  Prepare(frame, alpha);
  if (mask) mask->create(size_, CV_8UC1);
  const std::size_t stride = static_cast<std::size_t>(p_.max_modes) * kModeFloats;
  for (int y = 0; y < size_.height; ++y) {
    const std::uint8_t* px = frame.ptr<std::uint8_t>(y);
    std::uint8_t* out = mask ? mask->ptr<std::uint8_t>(y) : nullptr;
    for (int x = 0; x < size_.width; ++x, px += 3) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(size_.width) + static_cast<std::size_t>(x);
      const bool background = UpdateOnePixel(p_, &model_[i * stride], used_[i], px, alpha);
      if (out) out[x] = background ? 0 : 255;
    }
  }
}

void PixelMixtures::UpdateMany(const std::vector<cv::Mat>& frames, const std::vector<float>& alphas) {
  if (frames.size() != alphas.size()) throw std::invalid_argument("PixelMixtures: one learning rate per frame");
  const std::size_t stride = static_cast<std::size_t>(p_.max_modes) * kModeFloats;
  const MixtureParams params = p_;
  std::vector<const std::uint8_t*> rows;
  for (std::size_t first = 0; first < frames.size();) {
    // A restart (the first frame, or a rate >= 1) resets the model: that frame alone.
    if (used_.empty() || alphas[first] >= 1.f) {
      Update(frames[first], alphas[first]);
      ++first;
      continue;
    }
    std::size_t last = first;
    for (; last < frames.size() && alphas[last] < 1.f; ++last) {
      float alpha = alphas[last];
      Prepare(frames[last], alpha);  // the checks; no restart, the model exists
    }
    // Pixel by pixel, every frame in turn: a pixel's modes stay in cache (the model is 100
    // bytes a pixel, 20 MB for a 720x288 field, and streaming it per frame bound Update()).
    rows.resize(last - first);
    // Pixels go kInterleave at a time, frame by frame: one pixel's update depends on its
    // previous one (a chain of divisions and compares), and interleaved independent
    // pixels let the processor overlap their chains.
    constexpr int kInterleave = 4;
    for (int y = 0; y < size_.height; ++y) {
      for (std::size_t f = first; f < last; ++f) rows[f - first] = frames[f].ptr<std::uint8_t>(y);
      const std::size_t row = static_cast<std::size_t>(y) * static_cast<std::size_t>(size_.width);
      for (int x0 = 0; x0 < size_.width; x0 += kInterleave) {
        const int group = std::min(kInterleave, size_.width - x0);
        float* m[kInterleave];
        std::uint8_t used[kInterleave];
        for (int g = 0; g < group; ++g) {
          const std::size_t i = row + static_cast<std::size_t>(x0 + g);
          m[g] = &model_[i * stride];
          used[g] = used_[i];
        }
        for (std::size_t f = first; f < last; ++f) {
          const std::uint8_t* px = rows[f - first] + 3 * x0;
          for (int g = 0; g < group; ++g) UpdateOnePixel(params, m[g], used[g], px + 3 * g, alphas[f]);
        }
        for (int g = 0; g < group; ++g) used_[row + static_cast<std::size_t>(x0 + g)] = used[g];
      }
    }
    first = last;
  }
}

void PixelMixtures::Freeze() {
  if (used_.empty()) throw std::logic_error("PixelMixtures: Freeze() before any Update()");
  const int K = p_.max_modes;
  const std::size_t pixels = used_.size();
  tests_.clear();
  tests_.reserve(pixels * kTestFloats * 5 / 4);
  offset_.assign(pixels + 1, 0);
  for (std::size_t i = 0; i < pixels; ++i) {
    const float* m = &model_[i * static_cast<std::size_t>(K) * kModeFloats];
    // Only modes whose preceding weights sum below TB can make a pixel background; the
    // first mode that fits (Tg) ends the search. Frozen weights: the prefix is fixed.
    float total = 0.f;
    for (int k = 0; k < used_[i] && total < p_.background_ratio; ++k) {
      const float* mode = m + k * kModeFloats;
      tests_.insert(tests_.end(), {mode[2], mode[3], mode[4], mode[1]});
      total += mode[0];
    }
    offset_[i + 1] = static_cast<std::uint32_t>(tests_.size() / kTestFloats);
  }
  frozen_ = true;
}

void PixelMixtures::Classify(const cv::Mat& frame, cv::Mat& mask) const {
  if (!frozen_) throw std::logic_error("PixelMixtures: Classify() before Freeze()");
  if (frame.type() != CV_8UC3 || frame.size() != size_)
    throw std::invalid_argument("PixelMixtures: frame type or size differs from the model's");
  mask.create(size_, CV_8UC1);
  const float Tb = p_.var_threshold, Tg = p_.var_threshold_gen;
  const float* tests = tests_.data();
  for (int y = 0; y < size_.height; ++y) {
    const std::uint8_t* px = frame.ptr<std::uint8_t>(y);
    std::uint8_t* out = mask.ptr<std::uint8_t>(y);
    const std::uint32_t* off = &offset_[static_cast<std::size_t>(y) * static_cast<std::size_t>(size_.width)];
    for (int x = 0; x < size_.width; ++x, px += 3) {
      const float d0 = px[0], d1 = px[1], d2v = px[2];
      std::uint8_t v = 255;
      for (std::uint32_t k = off[x]; k < off[x + 1]; ++k) {
        const float* test = tests + static_cast<std::size_t>(k) * kTestFloats;
        const float e0 = test[0] - d0, e1 = test[1] - d1, e2 = test[2] - d2v;
        const float dist2 = e0 * e0 + e1 * e1 + e2 * e2;
        if (dist2 < Tb * test[3]) {
          v = 0;
          break;
        }
        if (dist2 < Tg * test[3]) break;
      }
      out[x] = v;
    }
  }
}

cv::Mat PixelMixtures::BackgroundImage() const {
  cv::Mat image(size_, CV_8UC3, cv::Scalar::all(0));
  const int K = p_.max_modes;
  for (int y = 0; y < size_.height; ++y) {
    cv::Vec3b* out = image.ptr<cv::Vec3b>(y);
    for (int x = 0; x < size_.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(size_.width) + static_cast<std::size_t>(x);
      const float* m = &model_[i * static_cast<std::size_t>(K) * kModeFloats];
      float b = 0, g = 0, r = 0, total = 0;
      for (int k = 0; k < used_[i]; ++k) {
        const float* mode = m + k * kModeFloats;
        b += mode[0] * mode[2], g += mode[0] * mode[3], r += mode[0] * mode[4];
        total += mode[0];
        if (total > p_.background_ratio) break;
      }
      if (total > 0) out[x] = cv::Vec3b(cv::saturate_cast<std::uint8_t>(b / total),
                                        cv::saturate_cast<std::uint8_t>(g / total),
                                        cv::saturate_cast<std::uint8_t>(r / total));
    }
  }
  return image;
}

double PixelMixtures::MeanTestsPerPixel() const {
  if (offset_.size() < 2) return 0;
  return static_cast<double>(offset_.back()) / static_cast<double>(offset_.size() - 1);
}

}  // namespace swimcap::processing::segment
