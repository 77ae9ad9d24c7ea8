#include "affordbench/sim/render.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "affordbench/core/error.h"

namespace affordbench::render {
namespace {

// A 6 cm sphere of points, upper half red, lower half blue.
Scene SphereScene() {
  Scene scene;
  for (int i = 0; i < 2048; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / 2048, r = std::sqrt(1 - z * z), phi = i * 2.399963;
    ColouredPoint p;
    p.p_O = Eigen::Vector3f(0.03 * r * std::cos(phi), 0.03 * r * std::sin(phi), 0.03 * z);
    p.colour = z > 0 ? Rgb{220, 40, 40} : Rgb{40, 40, 220};
    scene.points.push_back(p);
  }
  return scene;
}

TEST(RenderScene, PointCloudFillsAPlausibleShareOfTheImage) {
  const Scene scene = SphereScene();
  const Image image = RenderScene(scene, 320, 240);
  ASSERT_EQ(image.width, 320);
  ASSERT_EQ(image.height, 240);
  ASSERT_EQ(image.rgb.size(), 320u * 240u * 3u);
  const int64_t drawn = CountPixelsUnlike(image, scene.background);
  // The sphere spans the image height: a disc of diameter ~240 px is ~45 000 px.
  EXPECT_GT(drawn, 20000);
  EXPECT_LT(drawn, 320 * 240 - 10000);  // corners stay background
  EXPECT_EQ(image.At(0, 0), scene.background);
}

TEST(RenderScene, RowsAreTopDownSoTheUpperHalfIsOnTop) {
  const Image image = RenderScene(SphereScene(), 200, 200);
  const Rgb top = image.At(100, 40), bottom = image.At(100, 160);
  EXPECT_GT(top.r, top.b) << "top pixel should be red (z > 0)";
  EXPECT_GT(bottom.b, bottom.r) << "bottom pixel should be blue (z < 0)";
}

TEST(RenderScene, GripperGlyphIsDrawnInItsColour) {
  Scene scene;
  scene.fit_points_and_pads = false;
  GripperGlyph g;
  g.colour = {46, 158, 68};
  scene.grippers.push_back(g);
  const Image image = RenderScene(scene, 160, 160);
  int64_t greenish = 0;
  for (int y = 0; y < 160; ++y) {
    for (int x = 0; x < 160; ++x) {
      const Rgb c = image.At(x, y);
      greenish += c.g > c.r + 30 && c.g > c.b + 30;
    }
  }
  EXPECT_GT(greenish, 1500);
}

TEST(RenderScene, BadSizeIsAnInputError) { EXPECT_THROW(RenderScene(Scene{}, 0, 10), InputError); }

TEST(Robotiq2f85GlyphBoxes, PadsSitAtTheOpeningAndMoveForwardWhenClosing) {
  const auto open = Robotiq2f85GlyphBoxes(0.085);
  ASSERT_EQ(open.size(), 6u);
  const GlyphBox& pad = open[5];                                       // +x pad
  EXPECT_NEAR(pad.centre_G.x() - pad.half_extent.x(), 0.0425, 1e-12);  // inner face
  EXPECT_NEAR(pad.centre_G.z(), 0.1303, 1e-12);
  EXPECT_NEAR(Robotiq2f85GlyphBoxes(0.0)[5].centre_G.z(), 0.1443, 1e-12);
}

TEST(EncodePng, WritesAValidPngOfTheImageSize) {
  Image image;
  image.width = 7;
  image.height = 3;
  image.rgb.assign(7 * 3 * 3, 200);
  const std::string png = EncodePng(image);
  ASSERT_GT(png.size(), 33u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  // IHDR: width and height, big-endian, at bytes 16..23.
  auto be32 = [&](size_t at) {
    return (uint8_t(png[at]) << 24) | (uint8_t(png[at + 1]) << 16) | (uint8_t(png[at + 2]) << 8) |
           uint8_t(png[at + 3]);
  };
  EXPECT_EQ(be32(16), 7u);
  EXPECT_EQ(be32(20), 3u);
  EXPECT_EQ(png.substr(png.size() - 8, 4), "IEND");
}

TEST(EncodePng, RenderedPictureEncodes) {
  const std::string png = EncodePng(RenderScene(SphereScene(), 320, 240));
  EXPECT_GT(png.size(), 1000u);
}

}  // namespace
}  // namespace affordbench::render
