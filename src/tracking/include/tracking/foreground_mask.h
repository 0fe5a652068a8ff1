#pragma once
// Which pixels of a reference template belong to the tracked tool: the template of a tool
// tip always holds some tissue behind the jaw, at another depth and not moving with the
// tool, and left unmasked that background pulls the NCC, the Fourier-Mellin estimate and the
// apparent disparity towards itself. In a rectified pair the tool's pixels agree between the
// left patch and the right patch cut at the tool's disparity; background pixels, at a
// different disparity, do not. The mask is made once, at initialisation, and is warped with
// the reference from then on.

#include <opencv2/core.hpp>

namespace palpation::tracking {

struct ForegroundMaskOptions {
  int diff_box_px = 5;             // local mean of |left - right| over this box
  double min_threshold = 6.0;      // grey levels: below this a pixel always counts as consistent
  double core_factor = 3.0;        // threshold = max(min_threshold, factor * median |diff| of the core)
  int core_px = 16;                // central square assumed to be on the tool (the click)
  double soft_sigma_px = 2.0;      // blur of the binary mask, so its edges carry little spectrum
  double min_fraction = 0.2;       // a mask covering less of the template is not trusted (all ones)
};

// left_patch, right_patch: CV_32F, same square size, centred on the tool point in each view.
// Returns a CV_32F soft mask in [0, 1] of that size.
cv::Mat stereo_consistency_mask(const cv::Mat& left_patch, const cv::Mat& right_patch,
                                const ForegroundMaskOptions& options = {});

// Initial disparity of the clicked point and its foreground, by semi-global block matching
// (cv::StereoSGBM) over the patch around the click: a single template cannot do this
// reliably, since a jaw is periodic along x (serrations), tilted in depth, and framed by
// tissue at another depth; SGBM's smoothness term resolves what one window cannot.
struct InitialDisparityOptions {
  int block_px = 5;                  // SGBM block size
  int core_px = 9;                   // valid disparities in this square at the click give the tool's
  // The nearest mode of those: at least this fraction of them within +/- mode_tolerance_px
  // (the tool is in front of the tissue; a periodic jaw makes SGBM pick the tissue's side).
  double min_mode_fraction = 0.25;
  double mode_tolerance_px = 1.0;
  double foreground_tolerance_px = 3.0;  // |d - d_click| counted as the tool (allows for its tilt)
  double soft_sigma_px = 2.0;        // blur of the binary mask
  double min_fraction = 0.2;         // less foreground than this in the template: mask not trusted
};

struct InitialDisparity {
  bool found = false;        // no valid disparity at the click: false
  double disparity_px = 0.0; // integer-ish (1/16 px) estimate, refined by NCC afterwards
  cv::Mat mask;              // CV_32F patch_px square soft foreground mask centred on the click
};

InitialDisparity initial_disparity(const cv::Mat& left_grey, const cv::Mat& right_grey, cv::Point2d click, int patch_px,
                                   double min_disparity_px, double max_disparity_px,
                                   const InitialDisparityOptions& options = {});

// The tool's pixels by colour: surgical instruments are grey steel or black, tissue is
// saturated red-orange-pink, so chroma separates them where depth cannot (a jaw pressing on
// tissue is at the tissue's depth). Pixels whose chroma (max - min of B, G, R) is below the
// threshold count as instrument, the component holding the click is kept, and it is grown a
// few pixels so that the jaw's outline (the edge gradient against the tissue) stays in the
// template: the outline is the only non-periodic cue along a serrated jaw.
struct ToolColourMaskOptions {
  double max_chroma = 40.0;     // grey levels of max(B,G,R) - min(B,G,R) counted as instrument
  double min_value = 0.0;       // darker than this counts as instrument too (black shafts have no reliable chroma)
  int core_px = 9;              // central square (the click) that must be mostly instrument
  double min_core_fraction = 0.6;  // of the core: less and the click is not on an instrument
  double min_fraction = 0.15;   // of the inner template (half the patch): less is not trusted
  double max_fraction = 0.92;   // more: no background to mask (the mask would change nothing)
  int grow_px = 2;              // dilation, so the outline's gradient stays in
  double soft_sigma_px = 1.5;   // blur of the binary mask
};

struct ToolColourMask {
  bool trusted = false;  // false: not an instrument at the click, or no background; mask all ones
  double fraction = 0.0; // instrument fraction of the inner template
  cv::Mat mask;          // CV_32F soft mask in [0, 1], the patch's size
};

// bgr_patch: CV_8UC3 square patch centred on the clicked point.
ToolColourMask tool_colour_mask(const cv::Mat& bgr_patch, const ToolColourMaskOptions& options = {});

}  // namespace palpation::tracking
