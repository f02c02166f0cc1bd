#pragma once

namespace tessera {

// Which renderer runs the path tracers: the wavefront renderer (render/wavefront.h), or the
// scalar loop of one path at a time that it is tested against. Other integrators always run
// scalar.
enum class RenderCore { Wavefront, Scalar };

}  // namespace tessera
