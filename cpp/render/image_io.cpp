#include "render/image_io.hpp"

#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace ea::render {
namespace {

/// OpenCV stores colour as BGR(A): swap red and blue for 3/4 channel images.
cv::Mat swap_red_blue(const cv::Mat& image) {
  if (image.channels() == 3) {
    cv::Mat out;
    cv::cvtColor(image, out, cv::COLOR_RGB2BGR);
    return out;
  }
  if (image.channels() == 4) {
    cv::Mat out;
    cv::cvtColor(image, out, cv::COLOR_RGBA2BGRA);
    return out;
  }
  return image;
}

}  // namespace

std::vector<uint8_t> encode_png(const cv::Mat& image, int compression) {
  require(!image.empty(), "image", "expected a non-empty image");
  require(image.dims == 2, "image", "expected a 2-D image (H, W) or (H, W, C)");
  require(image.depth() == CV_8U || image.depth() == CV_16U, "image", "expected uint8 or uint16 pixels");
  require(image.channels() == 1 || image.channels() == 3 || image.channels() == 4, "image",
          "expected 1, 3 (RGB) or 4 (RGBA) channels, got " + std::to_string(image.channels()));
  require(compression >= 0 && compression <= 9, "compression", "expected 0..9, got " + std::to_string(compression));
  std::vector<uint8_t> bytes;
  const std::vector<int> params = {cv::IMWRITE_PNG_COMPRESSION, compression};
  if (!cv::imencode(".png", swap_red_blue(image), bytes, params))
    throw std::runtime_error("encode_png: OpenCV could not encode the image");
  return bytes;
}

cv::Mat decode_png(const std::vector<uint8_t>& bytes) {
  static const uint8_t signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  require(bytes.size() >= 8 && std::equal(signature, signature + 8, bytes.begin()), "data",
          "expected PNG bytes (bad signature)");
  cv::Mat image = cv::imdecode(bytes, cv::IMREAD_UNCHANGED);
  require(!image.empty(), "data", "could not decode the PNG data");
  return swap_red_blue(image);
}

void write_png(const std::string& path, const cv::Mat& image, int compression) {
  require(!path.empty(), "path", "expected a file path");
  const std::vector<uint8_t> bytes = encode_png(image, compression);
  namespace fs = std::filesystem;
  const fs::path target(path);
  static std::atomic<unsigned> counter{0};
  fs::path temporary = target;
  temporary += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error("write_png: cannot open '" + temporary.string() + "' for writing");
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    out.close();
    if (!out) {
      std::error_code ignored;
      fs::remove(temporary, ignored);
      throw std::runtime_error("write_png: writing '" + temporary.string() + "' failed");
    }
  }
  std::error_code error;
  fs::rename(temporary, target, error);
  if (error) {
    std::error_code ignored;
    fs::remove(temporary, ignored);
    throw std::runtime_error("write_png: cannot rename to '" + path + "': " + error.message());
  }
}

cv::Mat read_png(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("read_png: cannot open '" + path + "'");
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  try {
    return decode_png(bytes);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error("read_png: '" + path + "' is not a readable PNG file");
  }
}

cv::Mat depth_to_millimetres(const Eigen::Ref<const RowMatrixXf>& depth) {
  require(depth.size() > 0, "depth", "expected a non-empty (H, W) depth image");
  cv::Mat out(int(depth.rows()), int(depth.cols()), CV_16UC1);
  for (int v = 0; v < out.rows; ++v) {
    uint16_t* row = out.ptr<uint16_t>(v);
    for (int u = 0; u < out.cols; ++u) {
      const float z = depth(v, u);
      row[u] = std::isfinite(z) && z > 0.0f ? uint16_t(std::min(65535.0f, std::round(1000.0f * z))) : uint16_t(0);
    }
  }
  return out;
}

RowMatrixXf millimetres_to_depth(const cv::Mat& millimetres) {
  require(millimetres.type() == CV_16UC1, "millimetres", "expected a uint16 (H, W) image");
  RowMatrixXf depth(millimetres.rows, millimetres.cols);
  for (int v = 0; v < millimetres.rows; ++v) {
    const uint16_t* row = millimetres.ptr<uint16_t>(v);
    for (int u = 0; u < millimetres.cols; ++u) depth(v, u) = 0.001f * row[u];
  }
  return depth;
}

}  // namespace ea::render
