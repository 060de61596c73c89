// Renderer of a build without EGL (EA_WITH_EGL=OFF): every construction throws a clear error.
#include <stdexcept>

#include "render/renderer.hpp"

namespace ea::render {

struct Renderer::Impl {};

Renderer::Renderer(const RendererOptions&) { throw std::runtime_error(kNoEglMessage); }
Renderer::~Renderer() = default;

const RendererInfo& Renderer::info() const { throw std::runtime_error(kNoEglMessage); }

void Renderer::render_into(const std::vector<VisualInstance>&, const std::vector<Camera>&,
                           const std::vector<ImageTargets>&) {
  throw std::runtime_error(kNoEglMessage);
}

int Renderer::cached_mesh_count() const { throw std::runtime_error(kNoEglMessage); }

}  // namespace ea::render
