#include "tracking/calibration_io.h"

#include <opencv2/core/persistence.hpp>

#include <locale>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <set>
#include <sstream>

namespace palpation::tracking {
namespace {

constexpr const char* kFormat = "palpation-stereo-calibration";
constexpr int kFormatVersion = 1;

std::string size_text(cv::Size s) { return std::to_string(s.width) + "x" + std::to_string(s.height); }

bool file_exists(const std::string& path) {
  std::ifstream f(path);
  return f.good();
}

// Reads a numeric matrix written by FileStorage (!!opencv-matrix) or as a (nested) sequence.
// Missing -> empty Mat, no error. Wrong kind -> error.
Result<cv::Mat> read_matrix(const cv::FileNode& parent, const std::string& key, const std::string& where) {
  using R = Result<cv::Mat>;
  const cv::FileNode n = parent[key];
  if (n.empty() || n.isNone()) return cv::Mat();
  cv::Mat m;
  try {
    if (n.isMap()) {
      n >> m;
    } else if (n.isSeq()) {
      std::vector<std::vector<double>> rows;
      bool nested = n.size() > 0 && (*n.begin()).isSeq();
      if (nested) {
        for (const auto& row : n) {
          std::vector<double> r;
          for (const auto& v : row) {
            if (!v.isReal() && !v.isInt()) return R::failure(where + ": " + key + " holds a non-number");
            r.push_back(static_cast<double>(v));
          }
          rows.push_back(r);
        }
      } else {
        std::vector<double> r;
        for (const auto& v : n) {
          if (!v.isReal() && !v.isInt()) return R::failure(where + ": " + key + " holds a non-number");
          r.push_back(static_cast<double>(v));
        }
        rows.push_back(r);
      }
      if (rows.empty() || rows[0].empty()) return R::failure(where + ": " + key + " is empty");
      m = cv::Mat(static_cast<int>(rows.size()), static_cast<int>(rows[0].size()), CV_64F);
      for (std::size_t i = 0; i < rows.size(); ++i) {
        if (rows[i].size() != rows[0].size()) return R::failure(where + ": " + key + " has rows of different lengths");
        for (std::size_t j = 0; j < rows[i].size(); ++j) m.at<double>(static_cast<int>(i), static_cast<int>(j)) = rows[i][j];
      }
    } else {
      return R::failure(where + ": " + key + " is not a matrix");
    }
  } catch (const cv::Exception&) {
    return R::failure(where + ": " + key + " is not a readable matrix");
  }
  if (m.empty()) return R::failure(where + ": " + key + " is not a readable matrix");
  if (m.channels() != 1) m = m.reshape(1, m.rows);
  cv::Mat d;
  m.convertTo(d, CV_64F);
  return d;
}

std::optional<double> read_number(const cv::FileNode& parent, const std::string& key) {
  const cv::FileNode n = parent[key];
  if (n.empty() || !(n.isReal() || n.isInt())) return std::nullopt;
  return static_cast<double>(n);
}

double read_double_or_nan(const cv::FileNode& parent, const std::string& key) {
  auto v = read_number(parent, key);
  return v ? *v : kNaN;
}

std::optional<cv::Rect> read_rect(const cv::FileNode& parent, const std::string& key) {
  const cv::FileNode n = parent[key];
  if (!n.isSeq() || n.size() != 4) return std::nullopt;
  int v[4];
  int k = 0;
  for (const auto& e : n) {
    if (!e.isInt()) return std::nullopt;
    v[k++] = static_cast<int>(e);
  }
  return cv::Rect(v[0], v[1], v[2], v[3]);
}

Status expect_shape(const cv::Mat& m, int rows, int cols, const std::string& name, const std::string& where) {
  if (m.rows != rows || m.cols != cols)
    return Status::failure(where + ": " + name + " is " + std::to_string(m.rows) + "x" + std::to_string(m.cols) +
                           ", expected " + std::to_string(rows) + "x" + std::to_string(cols));
  return Status::success();
}

// Distortion vectors of 4, 5, 8, 12 or 14 coefficients, stored as 1xN.
Result<cv::Mat> normalise_distortion(cv::Mat d, const std::string& name, const std::string& where) {
  if (d.empty()) return Result<cv::Mat>::failure(where + ": " + name + " is missing");
  if (d.rows != 1 && d.cols != 1) return Result<cv::Mat>::failure(where + ": " + name + " is not a vector");
  d = d.reshape(1, 1);
  const int n = d.cols;
  if (n != 4 && n != 5 && n != 8 && n != 12 && n != 14)
    return Result<cv::Mat>::failure(where + ": " + name + " has " + std::to_string(n) +
                                    " coefficients (OpenCV takes 4, 5, 8, 12 or 14)");
  return d.clone();
}

Result<StereoCalibration> read_calibration_node(const cv::FileNode& node, const std::string& where,
                                                bool compute_missing_rectification) {
  using R = Result<StereoCalibration>;
  StereoCalibration c;
  auto w = read_number(node, "image_width");
  auto h = read_number(node, "image_height");
  if (!w || !h) return R::failure(where + ": image_width/image_height missing (not a stereo calibration?)");
  if (*w < 1 || *h < 1 || *w > 100000 || *h > 100000 || *w != std::floor(*w) || *h != std::floor(*h))
    return R::failure(where + ": image size " + std::to_string(*w) + "x" + std::to_string(*h) + " is invalid");
  c.image_size = cv::Size(static_cast<int>(*w), static_cast<int>(*h));
  struct Slot {
    const char* key;
    cv::Mat* mat;
    bool required;
  };
  const Slot slots[] = {{"K1", &c.K1, true}, {"D1", &c.D1, true}, {"K2", &c.K2, true}, {"D2", &c.D2, true},
                        {"R", &c.R, true},   {"T", &c.T, true},   {"E", &c.E, false},  {"F", &c.F, false},
                        {"R1", &c.R1, false}, {"R2", &c.R2, false}, {"P1", &c.P1, false}, {"P2", &c.P2, false},
                        {"Q", &c.Q, false}};
  for (const auto& s : slots) {
    auto m = read_matrix(node, s.key, where);
    if (!m) return R::failure(m.error());
    if (m->empty() && s.required) return R::failure(where + ": " + s.key + " is missing");
    *s.mat = *m;
  }
  auto d1 = normalise_distortion(c.D1, "D1", where);
  if (!d1) return R::failure(d1.error());
  auto d2 = normalise_distortion(c.D2, "D2", where);
  if (!d2) return R::failure(d2.error());
  c.D1 = *d1;
  c.D2 = *d2;
  if ((c.T.rows == 1 && c.T.cols == 3) || (c.T.rows == 3 && c.T.cols == 1)) c.T = c.T.reshape(1, 3).clone();
  const int rect_present = !c.R1.empty() + !c.R2.empty() + !c.P1.empty() + !c.P2.empty() + !c.Q.empty();
  if (rect_present != 0 && rect_present != 5)
    return R::failure(where + ": rectification is incomplete (R1, R2, P1, P2, Q must all be present or all absent)");
  if (const cv::FileNode f = node["focus"]; !f.empty()) {
    if (!f.isInt()) return R::failure(where + ": focus is not an integer");
    c.focus = static_cast<int>(f);
  }
  if (const cv::FileNode u = node["unit"]; u.isString()) c.unit = static_cast<std::string>(u);
  if (const cv::FileNode b = node["board"]; b.isMap()) {
    ChessboardSpec spec;
    spec.cols = static_cast<int>(read_number(b, "cols").value_or(0));
    spec.rows = static_cast<int>(read_number(b, "rows").value_or(0));
    spec.square_size = read_number(b, "square_size").value_or(0);
    if (const cv::FileNode u = b["unit"]; u.isString()) spec.unit = static_cast<std::string>(u);
    if (auto st = validate_board(spec); !st) return R::failure(where + ": board: " + st.error());
    c.board = spec;
  }
  if (auto r = read_rect(node, "roi1")) c.roi1 = *r;
  if (auto r = read_rect(node, "roi2")) c.roi2 = *r;
  c.rms_left_px = read_double_or_nan(node, "rms_left_px");
  c.rms_right_px = read_double_or_nan(node, "rms_right_px");
  c.rms_stereo_px = read_double_or_nan(node, "rms_stereo_px");
  c.epipolar_rms_px = read_double_or_nan(node, "epipolar_rms_px");
  // Shapes of the core parameters before anything is computed from them.
  for (auto st : {expect_shape(c.K1, 3, 3, "K1", where), expect_shape(c.K2, 3, 3, "K2", where),
                  expect_shape(c.R, 3, 3, "R", where), expect_shape(c.T, 3, 1, "T", where)})
    if (!st) return R::failure(st.error());
  if (rect_present == 0 && compute_missing_rectification) {
    if (auto st = compute_rectification(c, 0.0); !st) return R::failure(where + ": " + st.error());
  } else if (c.E.empty() || c.F.empty()) {
    cv::Mat R1 = c.R1, R2 = c.R2, P1 = c.P1, P2 = c.P2, Q = c.Q;  // keep the file's rectification
    cv::Rect r1 = c.roi1, r2 = c.roi2;
    if (auto st = compute_rectification(c, 0.0); !st) return R::failure(where + ": " + st.error());
    c.R1 = R1, c.R2 = R2, c.P1 = P1, c.P2 = P2, c.Q = Q, c.roi1 = r1, c.roi2 = r2;
  }
  if (auto st = validate_calibration(c); !st) return R::failure(where + ": " + st.error());
  return c;
}

void write_matrix(cv::FileStorage& fs, const char* key, const cv::Mat& m) {
  if (!m.empty()) fs << key << m;
}

void write_calibration_fields(cv::FileStorage& fs, const StereoCalibration& c) {
  if (c.focus) fs << "focus" << *c.focus;
  fs << "image_width" << c.image_size.width << "image_height" << c.image_size.height;
  fs << "unit" << c.unit;
  write_matrix(fs, "K1", c.K1);
  write_matrix(fs, "D1", c.D1);
  write_matrix(fs, "K2", c.K2);
  write_matrix(fs, "D2", c.D2);
  write_matrix(fs, "R", c.R);
  write_matrix(fs, "T", c.T);
  write_matrix(fs, "E", c.E);
  write_matrix(fs, "F", c.F);
  write_matrix(fs, "R1", c.R1);
  write_matrix(fs, "R2", c.R2);
  write_matrix(fs, "P1", c.P1);
  write_matrix(fs, "P2", c.P2);
  write_matrix(fs, "Q", c.Q);
  if (c.roi1.area() > 0) fs << "roi1" << "[:" << c.roi1.x << c.roi1.y << c.roi1.width << c.roi1.height << "]";
  if (c.roi2.area() > 0) fs << "roi2" << "[:" << c.roi2.x << c.roi2.y << c.roi2.width << c.roi2.height << "]";
  fs << "baseline" << c.baseline();  // informational: |T|, recomputed on load
  auto number = [&](const char* key, double v) {
    if (std::isfinite(v)) fs << key << v;
  };
  number("rms_left_px", c.rms_left_px);
  number("rms_right_px", c.rms_right_px);
  number("rms_stereo_px", c.rms_stereo_px);
  number("epipolar_rms_px", c.epipolar_rms_px);
  if (c.board) {
    fs << "board" << "{" << "cols" << c.board->cols << "rows" << c.board->rows << "square_size"
       << c.board->square_size << "unit" << c.board->unit << "}";
  }
}

// Writes to a temporary file and renames it, so a failed write never leaves half a file.
Status write_file(const std::string& path, const std::vector<StereoCalibration>& set) {
  const std::string tmp = path + ".tmp.yaml";
  try {
    cv::FileStorage fs(tmp, cv::FileStorage::WRITE | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened()) return Status::failure(path + ": cannot open for writing");
    fs << "format" << kFormat << "format_version" << kFormatVersion;
    if (set.size() == 1) {
      write_calibration_fields(fs, set.front());
    } else {
      fs << "calibrations" << "[";
      for (const auto& c : set) {
        fs << "{";
        write_calibration_fields(fs, c);
        fs << "}";
      }
      fs << "]";
    }
    fs.release();
  } catch (const cv::Exception& ex) {
    std::remove(tmp.c_str());
    return Status::failure(path + ": cannot write (" + ex.err + ")");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return Status::failure(path + ": cannot write (rename failed)");
  }
  return Status::success();
}

std::string focus_text(const std::optional<int>& f) { return f ? std::to_string(*f) : std::string("any"); }

Result<cv::FileStorage> open_yaml(const std::string& path) {
  using R = Result<cv::FileStorage>;
  if (!file_exists(path)) return R::failure(path + ": no such file");
  try {
    cv::FileStorage fs(path, cv::FileStorage::READ);
    if (!fs.isOpened()) return R::failure(path + ": not an OpenCV YAML/XML file");
    return fs;
  } catch (const cv::Exception&) {
    return R::failure(path + ": corrupt or not an OpenCV FileStorage file");
  }
}

}  // namespace

Status validate_calibration(const StereoCalibration& c) {
  if (c.image_size.width <= 0 || c.image_size.height <= 0) return Status::failure("image size is missing");
  auto finite = [](const cv::Mat& m) { return !m.empty() && cv::checkRange(m); };
  struct Check {
    const char* name;
    const cv::Mat* m;
    int rows, cols;
  };
  const Check checks[] = {{"K1", &c.K1, 3, 3}, {"K2", &c.K2, 3, 3}, {"R", &c.R, 3, 3},   {"T", &c.T, 3, 1},
                          {"R1", &c.R1, 3, 3}, {"R2", &c.R2, 3, 3}, {"P1", &c.P1, 3, 4}, {"P2", &c.P2, 3, 4},
                          {"Q", &c.Q, 4, 4}};
  for (const auto& k : checks) {
    if (k.m->empty()) return Status::failure(std::string(k.name) + " is missing");
    if (k.m->rows != k.rows || k.m->cols != k.cols)
      return Status::failure(std::string(k.name) + " is " + std::to_string(k.m->rows) + "x" +
                             std::to_string(k.m->cols) + ", expected " + std::to_string(k.rows) + "x" +
                             std::to_string(k.cols));
    if (k.m->type() != CV_64F) return Status::failure(std::string(k.name) + " is not a CV_64F matrix");
    if (!finite(*k.m)) return Status::failure(std::string(k.name) + " holds non-finite values");
  }
  for (const cv::Mat* d : {&c.D1, &c.D2})
    if (d->empty() || !finite(*d)) return Status::failure("distortion coefficients missing or non-finite");
  for (const cv::Mat* k : {&c.K1, &c.K2}) {
    if (!(k->at<double>(0, 0) > 0) || !(k->at<double>(1, 1) > 0) || std::abs(k->at<double>(2, 2) - 1.0) > 1e-9)
      return Status::failure("camera matrix is not a pinhole intrinsics matrix (fx, fy > 0, K[2][2] = 1)");
  }
  for (const cv::Mat* r : {&c.R, &c.R1, &c.R2}) {
    const double err = cv::norm(r->t() * *r - cv::Mat::eye(3, 3, CV_64F));
    if (err > 1e-3 || cv::determinant(*r) < 0) return Status::failure("a rotation matrix (R, R1 or R2) is not a rotation");
  }
  if (!(cv::norm(c.T) > 0)) return Status::failure("T is zero: no baseline");
  return Status::success();
}

Status check_image_size(const StereoCalibration& calib, cv::Size camera_size) {
  if (calib.image_size != camera_size)
    return Status::failure("calibration is for " + size_text(calib.image_size) + " images but the camera delivers " +
                           size_text(camera_size));
  return Status::success();
}

Result<std::vector<StereoCalibration>> load_calibration_set(const std::string& path) {
  using R = Result<std::vector<StereoCalibration>>;
  auto fs = open_yaml(path);
  if (!fs) return R::failure(fs.error());
  try {
    const cv::FileNode root = fs->root();
    std::vector<StereoCalibration> set;
    if (const cv::FileNode list = root["calibrations"]; !list.empty()) {
      if (!list.isSeq() || list.size() == 0) return R::failure(path + ": 'calibrations' is not a non-empty list");
      int k = 0;
      for (const auto& n : list) {
        auto c = read_calibration_node(n, path + " calibrations[" + std::to_string(k++) + "]", true);
        if (!c) return R::failure(c.error());
        set.push_back(*c);
      }
      std::set<std::optional<int>> seen;
      for (const auto& c : set)
        if (!seen.insert(c.focus).second) return R::failure(path + ": focus setting " + focus_text(c.focus) + " appears twice");
    } else if (!root["K1"].empty()) {
      auto c = read_calibration_node(root, path, true);
      if (!c) return R::failure(c.error());
      set.push_back(*c);
    } else if (!root["M1"].empty()) {
      return R::failure(path + ": an OpenCV stereo_calib file (M1, D1...), import it instead of loading it");
    } else {
      return R::failure(path + ": not a stereo calibration (no K1 and no 'calibrations' list)");
    }
    return set;
  } catch (const cv::Exception& ex) {
    return R::failure(path + ": unreadable calibration (" + ex.err + ")");
  }
}

Result<std::vector<std::optional<int>>> list_focus_settings(const std::string& path) {
  auto set = load_calibration_set(path);
  if (!set) return Result<std::vector<std::optional<int>>>::failure(set.error());
  std::vector<std::optional<int>> out;
  for (const auto& c : *set) out.push_back(c.focus);
  return out;
}

Result<StereoCalibration> load_calibration(const std::string& path, std::optional<int> focus) {
  using R = Result<StereoCalibration>;
  auto set = load_calibration_set(path);
  if (!set) return R::failure(set.error());
  std::string held;
  for (const auto& c : *set) held += (held.empty() ? "" : ", ") + focus_text(c.focus);
  if (!focus) {
    if (set->size() == 1) return set->front();
    return R::failure(path + ": holds focus settings " + held + ", choose one (--focus)");
  }
  for (const auto& c : *set)
    if (c.focus == focus) return c;
  for (const auto& c : *set)
    if (!c.focus && set->size() == 1) return c;  // a focus-independent calibration applies to all
  return R::failure(path + ": no calibration for focus setting " + std::to_string(*focus) + " (it holds " + held + ")");
}

Status save_calibration(const std::string& path, const StereoCalibration& calib) {
  if (auto st = validate_calibration(calib); !st) return Status::failure("not saved: " + st.error());
  return write_file(path, {calib});
}

Status save_calibration_set(const std::string& path, const std::vector<StereoCalibration>& set) {
  if (set.empty()) return Status::failure("not saved: empty calibration set");
  std::set<std::optional<int>> seen;
  for (const auto& c : set) {
    if (auto st = validate_calibration(c); !st) return Status::failure("not saved: " + st.error());
    if (!seen.insert(c.focus).second)
      return Status::failure("not saved: focus setting " + focus_text(c.focus) + " appears twice");
  }
  return write_file(path, set);
}

Status store_calibration(const std::string& path, const StereoCalibration& calib) {
  std::vector<StereoCalibration> set;
  if (file_exists(path)) {
    auto existing = load_calibration_set(path);
    if (!existing) return Status::failure("not overwriting " + path + ": " + existing.error());
    for (auto& c : *existing)
      if (c.focus != calib.focus) set.push_back(std::move(c));
    if (!calib.focus && !set.empty())
      return Status::failure("not saved: " + path + " holds focus settings; give this calibration a focus setting");
    if (calib.focus) {
      for (const auto& c : set)
        if (!c.focus)
          return Status::failure("not saved: " + path + " holds a focus-independent calibration; write another file");
    }
  }
  set.push_back(calib);
  return save_calibration_set(path, set);
}

Result<StereoCalibration> import_opencv_stereo(const std::string& intrinsics_path, const std::string& extrinsics_path,
                                               cv::Size image_size) {
  using R = Result<StereoCalibration>;
  if (image_size.width <= 0 || image_size.height <= 0)
    return R::failure("importing " + intrinsics_path + ": the image size must be given (the files do not hold it)");
  auto fi = open_yaml(intrinsics_path);
  if (!fi) return R::failure(fi.error());
  auto fe = open_yaml(extrinsics_path);
  if (!fe) return R::failure(fe.error());
  StereoCalibration c;
  c.image_size = image_size;
  try {
    const cv::FileNode ri = fi->root(), re = fe->root();
    struct Slot {
      const cv::FileNode* node;
      const std::string* path;
      const char* key;
      cv::Mat* mat;
      bool required;
    };
    const Slot slots[] = {{&ri, &intrinsics_path, "M1", &c.K1, true},  {&ri, &intrinsics_path, "D1", &c.D1, true},
                          {&ri, &intrinsics_path, "M2", &c.K2, true},  {&ri, &intrinsics_path, "D2", &c.D2, true},
                          {&re, &extrinsics_path, "R", &c.R, true},    {&re, &extrinsics_path, "T", &c.T, true},
                          {&re, &extrinsics_path, "R1", &c.R1, false}, {&re, &extrinsics_path, "R2", &c.R2, false},
                          {&re, &extrinsics_path, "P1", &c.P1, false}, {&re, &extrinsics_path, "P2", &c.P2, false},
                          {&re, &extrinsics_path, "Q", &c.Q, false}};
    for (const auto& s : slots) {
      auto m = read_matrix(*s.node, s.key, *s.path);
      if (!m) return R::failure(m.error());
      if (m->empty() && s.required)
        return R::failure(*s.path + ": " + s.key + " is missing (not an OpenCV stereo_calib " +
                          (s.node == &ri ? "intrinsics" : "extrinsics") + " file)");
      *s.mat = *m;
    }
  } catch (const cv::Exception& ex) {
    return R::failure(intrinsics_path + ": unreadable (" + ex.err + ")");
  }
  auto d1 = normalise_distortion(c.D1, "D1", intrinsics_path);
  if (!d1) return R::failure(d1.error());
  auto d2 = normalise_distortion(c.D2, "D2", intrinsics_path);
  if (!d2) return R::failure(d2.error());
  c.D1 = *d1;
  c.D2 = *d2;
  if (c.T.total() == 3) c.T = c.T.reshape(1, 3).clone();
  for (auto st : {expect_shape(c.K1, 3, 3, "M1", intrinsics_path), expect_shape(c.K2, 3, 3, "M2", intrinsics_path),
                  expect_shape(c.R, 3, 3, "R", extrinsics_path), expect_shape(c.T, 3, 1, "T", extrinsics_path)})
    if (!st) return R::failure(st.error());
  const int rect_present = !c.R1.empty() + !c.R2.empty() + !c.P1.empty() + !c.P2.empty() + !c.Q.empty();
  if (rect_present != 0 && rect_present != 5)
    return R::failure(extrinsics_path + ": rectification is incomplete (R1, R2, P1, P2, Q)");
  cv::Mat R1 = c.R1, R2 = c.R2, P1 = c.P1, P2 = c.P2, Q = c.Q;
  if (auto st = compute_rectification(c, 0.0); !st) return R::failure(extrinsics_path + ": " + st.error());
  if (rect_present == 5) {  // the sample's own rectification (it uses alpha = 1): keep it
    c.R1 = R1, c.R2 = R2, c.P1 = P1, c.P2 = P2, c.Q = Q;
    c.roi1 = c.roi2 = cv::Rect();
  }
  if (auto st = validate_calibration(c); !st) return R::failure(intrinsics_path + ": " + st.error());
  return c;
}

Result<StereoCalibration> import_ros_camera_info(const std::string& left_path, const std::string& right_path) {
  using R = Result<StereoCalibration>;
  auto read_text = [](const std::string& p) -> Result<std::string> {
    std::ifstream f(p);
    if (!f) return Result<std::string>::failure(p + ": no such file");
    std::ostringstream s;
    s.imbue(std::locale::classic());
    s << f.rdbuf();
    return s.str();
  };
  RosCameraInfo info[2];
  const std::string* paths[2] = {&left_path, &right_path};
  for (int k = 0; k < 2; ++k) {
    auto text = read_text(*paths[k]);
    if (!text) return R::failure(text.error());
    auto parsed = parse_ros_camera_info(*text);
    if (!parsed) return R::failure(*paths[k] + ": " + parsed.error());
    info[k] = *parsed;
  }
  if (info[0].image_size != info[1].image_size)
    return R::failure(right_path + ": image size " + size_text(info[1].image_size) + " differs from the left's " +
                      size_text(info[0].image_size));
  StereoCalibration c;
  c.image_size = info[0].image_size;
  c.unit = "m";  // ROS convention (REP 103); really the unit of the square size used
  c.K1 = info[0].K, c.D1 = info[0].D, c.R1 = info[0].R, c.P1 = info[0].P;
  c.K2 = info[1].K, c.D2 = info[1].D, c.R2 = info[1].R, c.P2 = info[1].P;
  const double f = c.P2.at<double>(0, 0);
  if (!(f > 0)) return R::failure(right_path + ": projection_matrix has no focal length");
  // P2 = K' [I | t'] in the rectified frame, t' = (Tx, Ty, 0), Tx = P2[0][3] / f.
  const double tx = c.P2.at<double>(0, 3) / f;
  const double ty = c.P2.at<double>(1, 3) / c.P2.at<double>(1, 1);
  if (!(std::abs(tx) > 0))
    return R::failure(right_path + ": projection_matrix has no baseline (P[0][3] = 0): is this the right camera?");
  const cv::Mat t_rect = (cv::Mat_<double>(3, 1) << tx, ty, 0.0);
  // Both rectified frames share orientation: X_r = R2^T (R1 X_l + t').
  c.R = c.R2.t() * c.R1;
  c.T = c.R2.t() * t_rect;
  const double cx1 = c.P1.at<double>(0, 2), cx2 = c.P2.at<double>(0, 2), cy = c.P1.at<double>(1, 2);
  // Q as cv::stereoRectify builds it (eq. 2.17: Z = f b / d).
  c.Q = (cv::Mat_<double>(4, 4) << 1, 0, 0, -cx1, 0, 1, 0, -cy, 0, 0, 0, c.P1.at<double>(0, 0), 0, 0, -1.0 / tx,
         (cx1 - cx2) / tx);
  const cv::Mat t = c.T;
  const cv::Mat tx_m = (cv::Mat_<double>(3, 3) << 0, -t.at<double>(2), t.at<double>(1), t.at<double>(2), 0,
                        -t.at<double>(0), -t.at<double>(1), t.at<double>(0), 0);
  c.E = tx_m * c.R;
  c.F = c.K2.inv().t() * c.E * c.K1.inv();
  if (std::abs(c.F.at<double>(2, 2)) > 1e-12) c.F /= c.F.at<double>(2, 2);
  if (auto st = validate_calibration(c); !st) return R::failure(left_path + ": " + st.error());
  return c;
}

}  // namespace palpation::tracking
