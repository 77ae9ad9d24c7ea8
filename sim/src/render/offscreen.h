// The OSMesa context the renderers share (private to sim/src/render): one context at a time,
// serialised by RenderMutex().
#pragma once

#include <GL/gl.h>
#include <GL/osmesa.h>

#include <cstdint>
#include <mutex>
#include <stdexcept>
#include <vector>

namespace affordbench::render {

// Held by every render call for its whole duration (OSMesa and its llvmpipe state are not
// shared between contexts here; one at a time keeps memory bounded).
inline std::mutex& RenderMutex() {
  static std::mutex m;
  return m;
}

// A new OSMesa context: RGBA colour, 24-bit depth, compatibility profile.
inline OSMesaContext CreateRgbaDepth24Context() {
  const int attribs[] = {
      OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_PROFILE, OSMESA_COMPAT_PROFILE, 0};
  OSMesaContext context = OSMesaCreateContextAttribs(attribs, nullptr);
  if (!context) throw std::runtime_error("render: OSMesaCreateContextAttribs failed");
  return context;
}

// OSMesa context + colour buffer, released on scope exit.
class OffscreenContext {
 public:
  OffscreenContext(int width, int height) : buffer_(static_cast<size_t>(width) * height * 4) {
    context_ = CreateRgbaDepth24Context();
    if (!OSMesaMakeCurrent(context_, buffer_.data(), GL_UNSIGNED_BYTE, width, height)) {
      OSMesaDestroyContext(context_);
      throw std::runtime_error("render: OSMesaMakeCurrent failed");
    }
  }
  ~OffscreenContext() { OSMesaDestroyContext(context_); }
  OffscreenContext(const OffscreenContext&) = delete;
  OffscreenContext& operator=(const OffscreenContext&) = delete;
  const std::vector<uint8_t>& buffer() const { return buffer_; }

 private:
  std::vector<uint8_t> buffer_;  // (height x width x 4) RGBA, rows bottom-up
  OSMesaContext context_ = nullptr;
};

}  // namespace affordbench::render
