#include "render/pointcloud.hpp"

#include <cmath>
#include <random>
#include <algorithm>
#include <array>

namespace ea::render {

PointCloud point_cloud_from_depth(const Camera& camera, const Eigen::Ref<const RowMatrixXf>& depth,
                                  const Eigen::Ref<const RowMatrixXu8>& rgb, const Eigen::Ref<const RowMatrixXi>& segmentation) {
  camera.validate("camera");
  const Intrinsics& k = camera.intrinsics;
  const int h = k.height, w = k.width;
  require(depth.rows() == h && depth.cols() == w, "depth",
          "expected shape (" + std::to_string(h) + ", " + std::to_string(w) + ") of the camera, got (" +
              std::to_string(depth.rows()) + ", " + std::to_string(depth.cols()) + ")");
  const bool with_rgb = rgb.size() > 0, with_segmentation = segmentation.size() > 0;
  if (with_rgb)
    require(rgb.rows() == h && rgb.cols() == 3 * w, "rgb",
            "expected shape (" + std::to_string(h) + ", " + std::to_string(w) + ", 3) of the camera, got (" +
                std::to_string(rgb.rows()) + ", " + std::to_string(rgb.cols() / 3) + ", 3)");
  if (with_segmentation)
    require(segmentation.rows() == h && segmentation.cols() == w, "segmentation",
            "expected shape (" + std::to_string(h) + ", " + std::to_string(w) + ") of the camera, got (" +
                std::to_string(segmentation.rows()) + ", " + std::to_string(segmentation.cols()) + ")");
  Eigen::Index n = 0;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) n += std::isfinite(depth(v, u)) && depth(v, u) > 0.0f;
  PointCloud cloud;
  cloud.has_colors = with_rgb;
  cloud.has_segmentation = with_segmentation;
  cloud.points.resize(n, 3);
  if (with_rgb) cloud.colors.resize(n, 3);
  if (with_segmentation) cloud.segmentation.resize(n);
  const Eigen::Matrix3d r = camera.world_from_camera.linear();
  const Eigen::Vector3d t = camera.world_from_camera.translation();
  Eigen::Index i = 0;
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const double z = depth(v, u);
      if (!(std::isfinite(z) && z > 0.0)) continue;
      const Eigen::Vector3d p((u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z);
      cloud.points.row(i) = (r * p + t).transpose();
      if (with_rgb) cloud.colors.row(i) << rgb(v, 3 * u), rgb(v, 3 * u + 1), rgb(v, 3 * u + 2);
      if (with_segmentation) cloud.segmentation[i] = segmentation(v, u);
      ++i;
    }
  }
  return cloud;
}

namespace {

PointCloud select(const PointCloud& in, const std::vector<Eigen::Index>& rows) {
  PointCloud out;
  out.has_colors = in.has_colors;
  out.has_segmentation = in.has_segmentation;
  const Eigen::Index n = Eigen::Index(rows.size());
  out.points.resize(n, 3);
  if (in.has_colors) out.colors.resize(n, 3);
  if (in.has_segmentation) out.segmentation.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    out.points.row(i) = in.points.row(rows[i]);
    if (in.has_colors) out.colors.row(i) = in.colors.row(rows[i]);
    if (in.has_segmentation) out.segmentation[i] = in.segmentation[rows[i]];
  }
  return out;
}

}  // namespace

PointCloud fuse_point_clouds(const std::vector<PointCloud>& clouds, const FuseOptions& options) {
  require(!(options.crop_min.array().isNaN().any() || options.crop_max.array().isNaN().any()), "crop_min",
          "expected crop bounds without NaN");
  require((options.crop_min.array() <= options.crop_max.array()).all(), "crop_max", "expected crop_max >= crop_min");
  require(std::isfinite(options.voxel_size) && options.voxel_size >= 0.0, "voxel_size",
          "expected a finite voxel size >= 0, got " + std::to_string(options.voxel_size));
  require(options.num_points >= 0, "num_points", "expected num_points >= 0, got " + std::to_string(options.num_points));
  bool colors = !clouds.empty(), ids = !clouds.empty();
  Eigen::Index total = 0;
  for (std::size_t c = 0; c < clouds.size(); ++c) {
    const PointCloud& cloud = clouds[c];
    const std::string name = "clouds[" + std::to_string(c) + "]";
    require(cloud.points.cols() == 3, name + ".points", "expected shape (N, 3)");
    require_finite(cloud.points, name + ".points");
    require(!cloud.has_colors || cloud.colors.rows() == cloud.size(), name + ".colors",
            "expected one colour per point (" + std::to_string(cloud.size()) + "), got " + std::to_string(cloud.colors.rows()));
    require(!cloud.has_segmentation || cloud.segmentation.size() == cloud.size(), name + ".segmentation",
            "expected one id per point (" + std::to_string(cloud.size()) + "), got " +
                std::to_string(cloud.segmentation.size()));
    colors = colors && cloud.has_colors;
    ids = ids && cloud.has_segmentation;
    total += cloud.size();
  }

  // Concatenate and crop.
  PointCloud cropped;
  cropped.has_colors = colors;
  cropped.has_segmentation = ids;
  cropped.points.resize(total, 3);
  if (colors) cropped.colors.resize(total, 3);
  if (ids) cropped.segmentation.resize(total);
  Eigen::Index n = 0;
  for (const PointCloud& cloud : clouds) {
    for (Eigen::Index i = 0; i < cloud.size(); ++i) {
      const Eigen::Vector3d p = cloud.points.row(i).transpose();
      if ((p.array() < options.crop_min.array()).any() || (p.array() > options.crop_max.array()).any()) continue;
      cropped.points.row(n) = p.transpose();
      if (colors) cropped.colors.row(n) = cloud.colors.row(i);
      if (ids) cropped.segmentation[n] = cloud.segmentation[i];
      ++n;
    }
  }
  cropped.points.conservativeResize(n, 3);
  if (colors) cropped.colors.conservativeResize(n, 3);
  if (ids) cropped.segmentation.conservativeResize(n);

  // Voxel downsample: voxels in order of first occupancy (deterministic), nearest point to centroid.
  PointCloud reduced;
  if (options.voxel_size > 0.0 && n > 0) {
    // Integer cell of every point, then one sort groups points by cell (ties by point index).
    std::vector<std::array<int64_t, 3>> cells(static_cast<std::size_t>(n));
    std::array<int64_t, 3> lo, hi;
    lo.fill(std::numeric_limits<int64_t>::max());
    hi.fill(std::numeric_limits<int64_t>::min());
    for (Eigen::Index i = 0; i < n; ++i)
      for (int d = 0; d < 3; ++d) {
        const double cell = std::floor(cropped.points(i, d) / options.voxel_size);
        if (!(std::abs(cell) < 1e15))
          throw std::invalid_argument("voxel_size: too small for the point coordinates (voxel index overflow)");
        cells[i][d] = int64_t(cell);
        lo[d] = std::min(lo[d], cells[i][d]);
        hi[d] = std::max(hi[d], cells[i][d]);
      }
    auto bits_for = [](uint64_t range) {
      int b = 0;
      while (b < 63 && (uint64_t(1) << b) <= range) ++b;
      return b;
    };
    const int index_bits = bits_for(uint64_t(n));
    int cell_bits[3], total_bits = index_bits;
    for (int d = 0; d < 3; ++d) total_bits += (cell_bits[d] = bits_for(uint64_t(hi[d] - lo[d])));
    std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
    if (total_bits <= 64) {
      // Packed (cell, index) keys: a plain integer sort.
      std::vector<uint64_t> keys(static_cast<std::size_t>(n));
      for (Eigen::Index i = 0; i < n; ++i) {
        uint64_t key = 0;
        for (int d = 0; d < 3; ++d) key = (key << cell_bits[d]) | uint64_t(cells[i][d] - lo[d]);
        keys[i] = (key << index_bits) | uint64_t(i);
      }
      std::sort(keys.begin(), keys.end());
      const uint64_t mask = (uint64_t(1) << index_bits) - 1;
      for (Eigen::Index i = 0; i < n; ++i) order[i] = Eigen::Index(keys[i] & mask);
    } else {
      for (Eigen::Index i = 0; i < n; ++i) order[i] = i;
      std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) {
        return cells[a] != cells[b] ? cells[a] < cells[b] : a < b;
      });
    }
    // Each run of equal cells is one voxel; its first entry has the smallest point index.
    std::vector<Eigen::Index> chosen_by_first(static_cast<std::size_t>(n), -1);  // first point of a voxel -> chosen
    for (std::size_t begin = 0; begin < order.size();) {
      std::size_t end = begin + 1;
      while (end < order.size() && cells[order[end]] == cells[order[begin]]) ++end;
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
      for (std::size_t j = begin; j < end; ++j) centroid += cropped.points.row(order[j]).transpose();
      centroid /= double(end - begin);
      Eigen::Index best = order[begin];
      double best_distance = std::numeric_limits<double>::infinity();
      for (std::size_t j = begin; j < end; ++j) {
        const double d = (cropped.points.row(order[j]).transpose() - centroid).squaredNorm();
        if (d < best_distance) best_distance = d, best = order[j];
      }
      chosen_by_first[order[begin]] = best;
      begin = end;
    }
    std::vector<Eigen::Index> rows;
    for (Eigen::Index i = 0; i < n; ++i)
      if (chosen_by_first[i] >= 0) rows.push_back(chosen_by_first[i]);
    reduced = select(cropped, rows);
  } else {
    reduced = std::move(cropped);
  }

  if (options.num_points <= 0) return reduced;
  const Eigen::Index m = reduced.size(), target = options.num_points;
  if (m == 0) {
    PointCloud empty;
    empty.has_colors = colors;
    empty.has_segmentation = ids;
    empty.points = RowMatrixXd::Zero(target, 3);
    if (colors) empty.colors.setZero(target, 3);
    if (ids) empty.segmentation = Eigen::VectorXi::Constant(target, -1);
    return empty;
  }
  std::mt19937_64 engine(options.seed);
  std::vector<Eigen::Index> rows(static_cast<std::size_t>(m));
  for (Eigen::Index i = 0; i < m; ++i) rows[i] = i;
  if (m >= target) {
    // Partial Fisher–Yates: the first `target` entries are a uniform subset.
    for (Eigen::Index i = 0; i < target; ++i) {
      std::uniform_int_distribution<Eigen::Index> pick(i, m - 1);
      std::swap(rows[i], rows[pick(engine)]);
    }
    rows.resize(static_cast<std::size_t>(target));
  } else {
    std::uniform_int_distribution<Eigen::Index> pick(0, m - 1);
    while (Eigen::Index(rows.size()) < target) rows.push_back(pick(engine));
  }
  return select(reduced, rows);
}

}  // namespace ea::render
