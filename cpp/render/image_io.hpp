#pragma once
/// PNG encoding/decoding and atomic PNG files (OpenCV imgcodecs). Colour images are RGB(A) order.
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "common/types.hpp"

namespace ea::render {

/// PNG bytes of `image`: CV_8UC1/3/4 or CV_16UC1/3/4; 3 channels are RGB, 4 are RGBA.
/// compression: 0 (fastest) .. 9 (smallest). Throws std::invalid_argument naming `image`.
std::vector<uint8_t> encode_png(const cv::Mat& image, int compression = 3);
/// Decodes PNG bytes (8 or 16 bit, channel count preserved, RGB(A) order). Throws std::invalid_argument.
cv::Mat decode_png(const std::vector<uint8_t>& bytes);
/// Writes `image` (as encode_png) to `path` atomically: a temporary file in the same directory,
/// then rename. Throws std::runtime_error on I/O failure.
void write_png(const std::string& path, const cv::Mat& image, int compression = 3);
/// Reads a PNG file (as decode_png). Throws std::runtime_error if it cannot be read.
cv::Mat read_png(const std::string& path);

/// Depth (m, H×W) as 16-bit millimetres (CV_16UC1): round(1000 z); non-finite, <= 0 → 0; > 65.535 m → 65535.
cv::Mat depth_to_millimetres(const Eigen::Ref<const RowMatrixXf>& depth);
/// Inverse of depth_to_millimetres (0 stays 0): metres, H×W.
RowMatrixXf millimetres_to_depth(const cv::Mat& millimetres);

}  // namespace ea::render
