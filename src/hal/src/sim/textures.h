#pragma once
// Procedural textures of the simulated scenes, generated once per rig from the seed.

#include <opencv2/core.hpp>

#include <cstdint>
#include <functional>
#include <memory>

namespace palpation::hal::sim {

// Zero-mean, unit-variance smooth noise (CV_32F) whose blobs are about `feature_px` across.
cv::Mat smooth_noise(const cv::Size& size, double feature_px, std::uint64_t key);

// Silicone phantom seen from above: flesh-coloured, multi-scale mottling down to ~0.3 mm and
// sparse pigment specks. `tint(u_mm, v_mm)` in 0..1 darkens the colour very slightly (the
// stiffer material of an inclusion; the thesis dyed its blind phantom so it could not be seen).
// Texel (i, j) is at plane coordinates (u0 + i / texels_per_mm, v0 + j / texels_per_mm).
cv::Mat phantom_texture(const cv::Size& size, double texels_per_mm, double u0_mm, double v0_mm,
                        const std::function<double(double, double)>& tint, std::uint64_t key);

// Deflated-lung surface: salmon-pink pleura with darker lobular mottling, anthracotic dots and
// fine vessels: landmark-rich at the 50x50-template scale (thesis ch. 3).
cv::Mat lung_texture(const cv::Size& size, double texels_per_mm, std::uint64_t key);

// Printed random-speckle plate of the linear stage target and the grey bench behind it.
cv::Mat plate_texture(const cv::Size& size, double texels_per_mm, std::uint64_t key);
cv::Mat bench_texture(const cv::Size& size, double texels_per_mm, std::uint64_t key);

// Process-wide cache of recently built textures by key (a few rigs with the same seed, e.g. the
// GUI re-creating its rig or tests, share one copy). `build` runs outside the lock.
std::shared_ptr<const cv::Mat> cached_texture(std::uint64_t key, const std::function<cv::Mat()>& build);

}  // namespace palpation::hal::sim
