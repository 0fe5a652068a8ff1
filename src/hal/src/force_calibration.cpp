// Force calibration against a reference sensor (hal/force_calibration.h).
#include <hal/force_calibration.h>

#include <core/csv.h>
#include <core/numbers.h>

#include <Eigen/Dense>
#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

namespace palpation::hal {
namespace {

// Reads the named columns of a CSV text; rows where an `optional` column is empty are skipped.
template <std::size_t N>
Result<std::vector<std::array<double, N>>> read_columns(const std::string& text, const std::string& name,
                                                        const std::array<const char*, N>& columns, std::size_t first_optional,
                                                        int* skipped, std::size_t max_rows) {
  using R = Result<std::vector<std::array<double, N>>>;
  std::vector<std::array<double, N>> rows;
  std::size_t pos = 0, line_no = 0;
  std::array<std::size_t, N> index{};
  bool have_header = false;
  std::size_t fields_needed = 0;
  int skip = 0;
  double last_time = -std::numeric_limits<double>::infinity();
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (csv::trim(line).empty()) continue;
    const auto fields = csv::split(line, true);
    if (!have_header) {
      const auto header = csv::split(csv::without_bom(line), true);
      for (std::size_t c = 0; c < N; ++c) {
        const auto it = std::find(header.begin(), header.end(), std::string_view(columns[c]));
        if (it == header.end()) return R::failure(name + ": no column " + columns[c] + " in the header line");
        index[c] = static_cast<std::size_t>(it - header.begin());
        fields_needed = std::max(fields_needed, index[c] + 1);
      }
      have_header = true;
      continue;
    }
    if (fields.size() < fields_needed)
      return R::failure(name + " line " + std::to_string(line_no) + ": " + std::to_string(fields.size()) + " fields, need " +
                        std::to_string(fields_needed));
    std::array<double, N> row{};
    bool lost = false;
    for (std::size_t c = 0; c < N; ++c) {
      const std::string_view f = fields[index[c]];
      if (c >= first_optional && f.empty()) {
        lost = true;
        break;
      }
      if (!numbers::parse_double(f, row[c]))
        return R::failure(name + " line " + std::to_string(line_no) + ": bad " + columns[c] + " " + csv::quote(f));
    }
    if (lost) {
      ++skip;
      continue;
    }
    if (row[0] < last_time) return R::failure(name + " line " + std::to_string(line_no) + ": time_s goes backwards");
    last_time = row[0];
    if (rows.size() >= max_rows) return R::failure(name + ": more than " + std::to_string(max_rows) + " rows");
    rows.push_back(row);
  }
  if (!have_header) return R::failure(name + ": empty file (no header line)");
  if (skipped) *skipped = skip;
  return rows;
}

// Features of one set of peaks: the first three common-mode-free shifts (the fourth is minus their sum).
Eigen::Vector3d features(const std::array<double, 4>& wl) {
  const double mean = 0.25 * (wl[0] + wl[1] + wl[2] + wl[3]);
  return {wl[0] - mean, wl[1] - mean, wl[2] - mean};
}

struct Pair {
  Eigen::Vector3d x;   // features at the reference sample's time (interpolated)
  std::array<double, 4> wl;
  Eigen::Vector2d f;   // reference force
  double t_ref;
};

// Reference samples (every `stride`-th) paired with the FBG stream at t_ref + offset.
std::vector<Pair> pair_up(const FbgRecording& fbg, const ReferenceRecording& ref, double offset, std::size_t stride) {
  std::vector<Pair> out;
  const auto& t = fbg.time_s;
  std::size_t k = 0;
  for (std::size_t j = 0; j < ref.time_s.size(); j += stride) {
    const double tf = ref.time_s[j] + offset;
    if (tf < t.front() || tf > t.back()) continue;
    while (k + 1 < t.size() && t[k + 1] < tf) ++k;
    if (k + 1 >= t.size()) break;
    const double span = t[k + 1] - t[k];
    const double a = span > 0 ? std::clamp((tf - t[k]) / span, 0.0, 1.0) : 0.0;
    if (span > 0.05) continue;  // a gap in the FBG stream: do not interpolate across it
    Pair p;
    for (int i = 0; i < 4; ++i) {
      const auto u = static_cast<std::size_t>(i);
      p.wl[u] = (1 - a) * fbg.wavelength_nm[k][u] + a * fbg.wavelength_nm[k + 1][u];
    }
    p.x = features(p.wl);
    p.f = {ref.fx_n[j], ref.fy_n[j]};
    p.t_ref = ref.time_s[j];
    out.push_back(p);
  }
  return out;
}

struct LinearFit {
  Eigen::Matrix<double, 4, 2> b;  // [features; 1] -> force
  double mse = std::numeric_limits<double>::infinity();
  bool ok = false;
};

LinearFit fit_linear(const std::vector<Pair>& pairs, std::size_t begin, std::size_t end) {
  LinearFit fit;
  if (end <= begin || end - begin < 8) return fit;
  // Centred normal equations (wavelength features are tiny shifts on a large mean); plain
  // doubles in the loops: this runs for every candidate clock offset.
  const double n = static_cast<double>(end - begin);
  double mx[3] = {0, 0, 0}, mf[2] = {0, 0};
  for (std::size_t i = begin; i < end; ++i) {
    for (int a = 0; a < 3; ++a) mx[a] += pairs[i].x[a];
    for (int b = 0; b < 2; ++b) mf[b] += pairs[i].f[b];
  }
  for (double& v : mx) v /= n;
  for (double& v : mf) v /= n;
  double xx[3][3] = {}, xy[3][2] = {}, yy = 0;
  for (std::size_t i = begin; i < end; ++i) {
    const double x[3] = {pairs[i].x[0] - mx[0], pairs[i].x[1] - mx[1], pairs[i].x[2] - mx[2]};
    const double f[2] = {pairs[i].f[0] - mf[0], pairs[i].f[1] - mf[1]};
    for (int a = 0; a < 3; ++a) {
      for (int c = a; c < 3; ++c) xx[a][c] += x[a] * x[c];
      xy[a][0] += x[a] * f[0];
      xy[a][1] += x[a] * f[1];
    }
    yy += f[0] * f[0] + f[1] * f[1];
  }
  Eigen::Matrix3d exx;
  Eigen::Matrix<double, 3, 2> exy;
  for (int a = 0; a < 3; ++a) {
    for (int c = 0; c < 3; ++c) exx(a, c) = a <= c ? xx[a][c] : xx[c][a];
    exy(a, 0) = xy[a][0];
    exy(a, 1) = xy[a][1];
  }
  const Eigen::CompleteOrthogonalDecomposition<Eigen::Matrix3d> cod(exx);
  if (cod.rank() < 2) return fit;
  const Eigen::Matrix<double, 3, 2> w = cod.solve(exy);
  const double sse = std::max(0.0, yy - (w.transpose() * exy).trace());
  const Eigen::Vector3d emx(mx[0], mx[1], mx[2]);
  const Eigen::Vector2d emf(mf[0], mf[1]);
  fit.b.topRows<3>() = w;
  fit.b.row(3) = (emf - w.transpose() * emx).transpose();
  fit.mse = sse / n;
  fit.ok = w.allFinite();
  return fit;
}

double score(const FbgRecording& fbg, const ReferenceRecording& ref, double offset, std::size_t stride, std::size_t min_pairs) {
  const auto pairs = pair_up(fbg, ref, offset, stride);
  if (pairs.size() < min_pairs) return std::numeric_limits<double>::infinity();
  const LinearFit f = fit_linear(pairs, 0, pairs.size());
  return f.ok ? f.mse : std::numeric_limits<double>::infinity();
}

}  // namespace

Result<FbgRecording> parse_fbg_csv(const std::string& text, const std::string& name, int* skipped, std::size_t max_rows) {
  auto rows = read_columns<5>(text, name, {"time_s", "wl1_nm", "wl2_nm", "wl3_nm", "wl4_nm"}, 1, skipped, max_rows);
  if (!rows) return Error{rows.error()};
  FbgRecording r;
  r.time_s.reserve(rows->size());
  r.wavelength_nm.reserve(rows->size());
  for (const auto& row : *rows) {
    if (row[1] <= 0 || row[2] <= 0 || row[3] <= 0 || row[4] <= 0) {  // a lost peak written as 0
      if (skipped) ++*skipped;
      continue;
    }
    r.time_s.push_back(row[0]);
    r.wavelength_nm.push_back({row[1], row[2], row[3], row[4]});
  }
  return r;
}

Result<ReferenceRecording> parse_reference_csv(const std::string& text, const std::string& name, int* skipped,
                                               std::size_t max_rows) {
  auto rows = read_columns<3>(text, name, {"time_s", "fx_n", "fy_n"}, 1, skipped, max_rows);
  if (!rows) return Error{rows.error()};
  ReferenceRecording r;
  for (const auto& row : *rows) {
    r.time_s.push_back(row[0]);
    r.fx_n.push_back(row[1]);
    r.fy_n.push_back(row[2]);
  }
  return r;
}

Result<ForceCalibrationReport> calibrate_force(const FbgRecording& fbg, const ReferenceRecording& ref,
                                               const ForceCalibrationOptions& o) {
  using R = Result<ForceCalibrationReport>;
  if (fbg.time_s.size() < 100 || fbg.wavelength_nm.size() != fbg.time_s.size())
    return R::failure("force calibration: need at least 100 FBG samples with four peaks, got " + std::to_string(fbg.time_s.size()));
  if (ref.time_s.size() < 50 || ref.fx_n.size() != ref.time_s.size() || ref.fy_n.size() != ref.time_s.size())
    return R::failure("force calibration: need at least 50 reference samples, got " + std::to_string(ref.time_s.size()));
  if (!(o.max_offset_s >= 0 && o.max_offset_s <= 10 && o.coarse_step_s > 0 && o.fine_step_s > 0 && o.holdout_fraction > 0 &&
        o.holdout_fraction < 0.9))
    return R::failure("force calibration: bad options");

  {  // The reference must push in more than one direction, or one row of the matrix is unobservable.
    double sxx = 0, syy = 0, sxy = 0, mx = 0, my = 0;
    const double n = static_cast<double>(ref.time_s.size());
    for (std::size_t j = 0; j < ref.time_s.size(); ++j) {
      mx += ref.fx_n[j];
      my += ref.fy_n[j];
    }
    mx /= n;
    my /= n;
    for (std::size_t j = 0; j < ref.time_s.size(); ++j) {
      const double a = ref.fx_n[j] - mx, b = ref.fy_n[j] - my;
      sxx += a * a;
      syy += b * b;
      sxy += a * b;
    }
    // Eigenvalues of the 2x2 scatter: the smaller must not vanish against the larger.
    const double tr = sxx + syy, det = sxx * syy - sxy * sxy;
    const double disc = std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
    const double big = 0.5 * tr + disc, small = 0.5 * tr - disc;
    if (!(big > 0) || !std::isfinite(big) || small < 0.0025 * big)
      return R::failure("force calibration: the reference force does not span both axes (push the tool in several directions)");
  }
  // 1. The clock offset: coarse grid on a strided subset, then a fine grid around the best with more samples.
  const std::size_t stride = std::max<std::size_t>(1, ref.time_s.size() / std::max<std::size_t>(100, o.coarse_points));
  const std::size_t min_pairs = std::max<std::size_t>(20, ref.time_s.size() / stride / 4);
  double best = std::numeric_limits<double>::infinity(), best_offset = 0;
  const int coarse_n = static_cast<int>(std::ceil(o.max_offset_s / o.coarse_step_s));
  for (int k = -coarse_n; k <= coarse_n; ++k) {
    const double off = std::clamp(k * o.coarse_step_s, -o.max_offset_s, o.max_offset_s);
    const double s = score(fbg, ref, off, stride, min_pairs);
    if (s < best) {
      best = s;
      best_offset = off;
    }
  }
  if (!std::isfinite(best))
    return R::failure("force calibration: the recordings do not overlap in time (within +/-" + std::to_string(o.max_offset_s) +
                      " s), or the wavelength shifts do not vary");
  const std::size_t fine_stride = std::max<std::size_t>(1, ref.time_s.size() / std::max<std::size_t>(100, 4 * o.coarse_points));
  const std::size_t fine_min = std::max<std::size_t>(20, ref.time_s.size() / fine_stride / 4);
  const int fine_n = static_cast<int>(std::ceil(2 * o.coarse_step_s / o.fine_step_s));
  std::vector<double> offs, scores;
  for (int k = -fine_n; k <= fine_n; ++k) {
    const double off = best_offset + k * o.fine_step_s;
    if (off < -o.max_offset_s - 1e-12 || off > o.max_offset_s + 1e-12) continue;
    offs.push_back(off);
    scores.push_back(score(fbg, ref, off, fine_stride, fine_min));
  }
  const auto imin = static_cast<std::size_t>(std::min_element(scores.begin(), scores.end()) - scores.begin());
  double offset = offs[imin];
  if (imin > 0 && imin + 1 < offs.size() && std::isfinite(scores[imin - 1]) && std::isfinite(scores[imin + 1])) {
    const double a = scores[imin - 1], b = scores[imin], c = scores[imin + 1];
    const double den = a - 2 * b + c;
    if (den > 0) offset += 0.5 * (a - c) / den * o.fine_step_s;
  }

  // 2. Fit on the first part, hold out the last.
  const auto pairs = pair_up(fbg, ref, offset, 1);
  const auto test_n = static_cast<std::size_t>(std::llround(o.holdout_fraction * static_cast<double>(pairs.size())));
  if (pairs.size() < 40 || test_n < 10)
    return R::failure("force calibration: only " + std::to_string(pairs.size()) + " reference samples overlap the FBG recording");
  const std::size_t train_n = pairs.size() - test_n;
  const LinearFit fit = fit_linear(pairs, 0, train_n);
  if (!fit.ok)
    return R::failure("force calibration: the wavelength shifts are rank-deficient (the reference force must span both axes)");
  {
    Eigen::MatrixXd f(static_cast<Eigen::Index>(train_n), 2);
    for (std::size_t i = 0; i < train_n; ++i) f.row(static_cast<Eigen::Index>(i)) = pairs[i].f.transpose();
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(f.rowwise() - f.colwise().mean());
    const auto sv = svd.singularValues();
    if (!(sv(0) > 0) || sv(1) < 0.05 * sv(0))
      return R::failure("force calibration: the reference force does not span both axes (push the tool in several directions)");
  }
  // Force = W^T [g1 g2 g3] + c with g = D wl; as a 2x4 matrix on all four shifts: C = [W^T 0] D
  // (so C 1 = 0: the common mode has no effect), and rest wavelengths with C (wl - rest) = W^T g + c.
  const Eigen::Matrix4d d = Eigen::Matrix4d::Identity() - Eigen::Matrix4d::Constant(0.25);
  Eigen::Matrix<double, 2, 4> c0 = Eigen::Matrix<double, 2, 4>::Zero();
  c0.leftCols<3>() = fit.b.topRows<3>().transpose();
  const Eigen::Matrix<double, 2, 4> cmat = c0 * d;
  const Eigen::Vector2d intercept = fit.b.row(3).transpose();
  // Prior rest: the peaks while the reference reads (nearly) nothing, else the median peaks.
  double fmax = 0;
  for (std::size_t i = 0; i < train_n; ++i) fmax = std::max(fmax, pairs[i].f.norm());
  Eigen::Vector4d prior = Eigen::Vector4d::Zero();
  int unloaded = 0;
  for (std::size_t i = 0; i < train_n; ++i) {
    if (pairs[i].f.norm() <= 0.05 * fmax) {
      for (int k = 0; k < 4; ++k) prior[k] += pairs[i].wl[static_cast<std::size_t>(k)];
      ++unloaded;
    }
  }
  if (unloaded > 0) prior /= unloaded;
  else
    for (int k = 0; k < 4; ++k) {
      std::vector<double> v;
      for (std::size_t i = 0; i < train_n; ++i) v.push_back(pairs[i].wl[static_cast<std::size_t>(k)]);
      std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
      prior[k] = v[v.size() / 2];
    }
  // Smallest change of the prior with C rest = -intercept: rest = prior + C^T (C C^T)^-1 (-intercept - C prior).
  const Eigen::Matrix2d cct = cmat * cmat.transpose();
  if (std::abs(cct.determinant()) < 1e-12 * std::max(1.0, cct.squaredNorm()))
    return R::failure("force calibration: the fitted matrix is singular");
  const Eigen::Vector4d rest = prior + cmat.transpose() * cct.inverse() * (-intercept - cmat * prior);

  ForceCalibrationReport rep;
  rep.offset_s = offset;
  rep.calibration.matrix_n_per_nm = cmat;
  for (int k = 0; k < 4; ++k) rep.calibration.rest_wavelength_nm[static_cast<std::size_t>(k)] = rest[k];
  rep.train_points = static_cast<int>(train_n);
  rep.test_points = static_cast<int>(test_n);

  // 3. Errors with the model as the sensor will apply it.
  auto predict = [&](const Pair& p) {
    ForceSample s;
    s.wavelength_nm = p.wl;
    apply_force_model(rep.calibration, s);
    return Eigen::Vector2d(s.fx_n, s.fy_n);
  };
  double train_sse = 0;
  for (std::size_t i = 0; i < train_n; ++i) train_sse += (predict(pairs[i]) - pairs[i].f).squaredNorm();
  rep.train_rmse_n = std::sqrt(train_sse / static_cast<double>(train_n));
  for (int axis = 0; axis < 2; ++axis) {
    double sse = 0, maxe = 0, mean = 0;
    for (std::size_t i = train_n; i < pairs.size(); ++i) mean += pairs[i].f[axis];
    mean /= static_cast<double>(test_n);
    double sst = 0;
    for (std::size_t i = train_n; i < pairs.size(); ++i) {
      const double e = predict(pairs[i])[axis] - pairs[i].f[axis];
      sse += e * e;
      maxe = std::max(maxe, std::abs(e));
      sst += (pairs[i].f[axis] - mean) * (pairs[i].f[axis] - mean);
    }
    AxisError& a = axis == 0 ? rep.fx : rep.fy;
    a.rmse_n = std::sqrt(sse / static_cast<double>(test_n));
    a.max_error_n = maxe;
    a.r2 = sst > 0 ? 1.0 - sse / sst : std::numeric_limits<double>::quiet_NaN();
  }
  if (!rep.calibration.matrix_n_per_nm.allFinite() || !std::isfinite(rep.fx.rmse_n) || !std::isfinite(rep.fy.rmse_n))
    return R::failure("force calibration: the least-squares solution is not finite");
  return rep;
}

Status save_fbg_calibration(const std::string& path, const FbgCalibration& cal) {
  try {
    cv::FileStorage fs(path, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened()) return Status::failure(path + ": cannot write");
    cv::Mat rest(1, 4, CV_64F), m(2, 4, CV_64F);
    for (int k = 0; k < 4; ++k) rest.at<double>(0, k) = cal.rest_wavelength_nm[static_cast<std::size_t>(k)];
    for (int r = 0; r < 2; ++r)
      for (int k = 0; k < 4; ++k) m.at<double>(r, k) = cal.matrix_n_per_nm(r, k);
    fs << "rest_wavelength_nm" << rest;
    fs << "matrix_n_per_nm" << m;
    fs.release();
  } catch (const cv::Exception& e) {
    return Status::failure(path + ": cannot write: " + e.what());
  }
  return Status::success();
}

Result<FbgCalibration> load_fbg_calibration(const std::string& path) {
  using R = Result<FbgCalibration>;
  FbgCalibration cal;
  try {
    cv::FileStorage fs(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened()) return R::failure(path + ": cannot open as a YAML calibration file");
    cv::Mat rest, m;
    fs["rest_wavelength_nm"] >> rest;
    fs["matrix_n_per_nm"] >> m;
    if (rest.empty()) return R::failure(path + ": no rest_wavelength_nm (1x4)");
    if (m.empty()) return R::failure(path + ": no matrix_n_per_nm (2x4)");
    if (rest.total() != 4 || rest.channels() != 1) return R::failure(path + ": rest_wavelength_nm must be 1x4");
    if (m.rows != 2 || m.cols != 4 || m.channels() != 1) return R::failure(path + ": matrix_n_per_nm must be 2x4");
    rest.convertTo(rest, CV_64F);
    m.convertTo(m, CV_64F);
    for (int k = 0; k < 4; ++k) {
      const double w = rest.at<double>(k);
      if (!std::isfinite(w) || w <= 0) return R::failure(path + ": rest_wavelength_nm must be finite and positive");
      cal.rest_wavelength_nm[static_cast<std::size_t>(k)] = w;
    }
    for (int r = 0; r < 2; ++r)
      for (int k = 0; k < 4; ++k) {
        const double v = m.at<double>(r, k);
        if (!std::isfinite(v)) return R::failure(path + ": matrix_n_per_nm must be finite");
        cal.matrix_n_per_nm(r, k) = v;
      }
  } catch (const cv::Exception& e) {
    std::string what = e.what();
    std::replace(what.begin(), what.end(), '\n', ' ');
    return R::failure(path + ": not a calibration file: " + what.substr(0, 200));
  }
  return cal;
}

}  // namespace palpation::hal
