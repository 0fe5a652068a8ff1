// Natural ordering, glob expansion and pairing of calibration images.
#include <tracking/calibration_images.h>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <filesystem>
#include <fstream>

namespace palpation::tracking {
namespace {

namespace fs = std::filesystem;

TEST(NaturalSort, NumbersCompareByValue) {
  std::vector<std::string> v = {"left10.jpg", "left2.jpg", "left1.jpg", "left02b.jpg", "left01.jpg", "right1.jpg",
                                "left.jpg",   "left100.jpg", "left9.jpg"};
  natural_sort(v);
  EXPECT_EQ(v, (std::vector<std::string>{"left.jpg", "left1.jpg", "left01.jpg", "left2.jpg", "left02b.jpg",
                                         "left9.jpg", "left10.jpg", "left100.jpg", "right1.jpg"}));
}

TEST(NaturalSort, IsAStrictWeakOrdering) {
  const std::vector<std::string> v = {"a", "a0", "a00", "a1", "a01", "a1b", "a10", "b", "", "9", "10", "x2y3", "x2y10",
                                      "/d/img_0007.png", "/d/img_12.png", "A1"};
  for (const auto& a : v) {
    EXPECT_FALSE(natural_less(a, a)) << a;
    for (const auto& b : v) {
      if (natural_less(a, b)) {
        EXPECT_FALSE(natural_less(b, a)) << a << " " << b;
      }
      if (a != b) {
        EXPECT_TRUE(natural_less(a, b) || natural_less(b, a)) << a << " " << b;
      }
      for (const auto& c : v) {
        if (natural_less(a, b) && natural_less(b, c)) {
          EXPECT_TRUE(natural_less(a, c)) << a << " " << b << " " << c;
        }
      }
    }
  }
  EXPECT_TRUE(natural_less("x2y3", "x2y10"));
  EXPECT_TRUE(natural_less("/d/img_0007.png", "/d/img_12.png"));
  EXPECT_TRUE(natural_less("99999999999999999999998", "99999999999999999999999"));  // no integer overflow
}

class ImageGlobs : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("palpation_globs_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  void touch(const std::string& name) { std::ofstream(dir_ / name) << "x"; }
  std::string pattern(const std::string& p) const { return (dir_ / p).string(); }
  fs::path dir_;
};

TEST_F(ImageGlobs, PairsByNaturalOrder) {
  for (int i : {1, 2, 10, 11}) {
    touch("left" + std::to_string(i) + ".png");
    touch("right" + std::to_string(i) + ".png");
  }
  auto pairs = pair_image_globs(pattern("left*.png"), pattern("right*.png"));
  ASSERT_TRUE(pairs.ok()) << pairs.error();
  ASSERT_EQ(pairs->size(), 4u);
  EXPECT_EQ(fs::path((*pairs)[1].left).filename(), "left2.png");
  EXPECT_EQ(fs::path((*pairs)[1].right).filename(), "right2.png");
  EXPECT_EQ(fs::path((*pairs)[3].left).filename(), "left11.png");
}

TEST_F(ImageGlobs, CountMismatchAndNoMatchAreErrors) {
  touch("left1.png");
  touch("left2.png");
  touch("right1.png");
  auto r = pair_image_globs(pattern("left*.png"), pattern("right*.png"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().find("matches 2 files"), std::string::npos) << r.error();
  EXPECT_NE(r.error().find("matches 1:"), std::string::npos) << r.error();
  auto none = pair_image_globs(pattern("nothing*.png"), pattern("right*.png"));
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.error().find("no file matches"), std::string::npos) << none.error();
}

TEST_F(ImageGlobs, UnreadableImageIsNamed) {
  touch("left1.png");  // not an image
  cv::imwrite(pattern("right1.png"), cv::Mat(8, 8, CV_8U, cv::Scalar(3)));
  auto pairs = pair_image_globs(pattern("left*.png"), pattern("right*.png"));
  ASSERT_TRUE(pairs.ok());
  auto images = load_image_pairs(*pairs);
  ASSERT_FALSE(images.ok());
  EXPECT_NE(images.error().find("left1.png: not a readable image"), std::string::npos) << images.error();
}

}  // namespace
}  // namespace palpation::tracking
