/* Plugin `perspective` (camera): pinhole camera.
 *
 * Parameters:
 *   integer   width, height  image size in pixels (default 1280 x 720)
 *   float     fov            horizontal field of view in degrees (default 30)
 *   float     nearClip       near clip distance (default 1e-4)
 *   float     farClip        far clip distance (default 1e4)
 *   transform toWorld        camera-to-world; the camera looks along +z with +y up
 *
 * Film x from 0 to 1 runs over camera-space x from +1 to -1 (today's Nori and Mitsuba:
 * camera +x is the lookat's "left", up x dir); CameraConvention::Nori2015 runs it from -1 to
 * +1 instead, as the 2015 ETH course code does. Film y runs from +y at the top to -y.
 */
#include <cmath>

#include "tessera/render/camera/camera.h"
#include "tessera/render/core/transform.h"

namespace tessera {

class Perspective final : public Camera {
public:
    explicit Perspective(const PropertyList& p) {
        width_ = p.getInteger("width", 1280);
        height_ = p.getInteger("height", 720);
        if (width_ <= 0) p.fail("width", "must be positive");
        if (height_ <= 0) p.fail("height", "must be positive");
        if (width_ > 65536) p.fail("width", "is larger than 65536");
        if (height_ > 65536) p.fail("height", "is larger than 65536");
        fov_ = p.getFloat("fov", 30.0f);
        if (!(fov_ > 0 && fov_ < 180)) p.fail("fov", "must lie in (0, 180) degrees");
        near_ = p.getFloat("nearClip", 1e-4f);
        far_ = p.getFloat("farClip", 1e4f);
        if (!(near_ >= 0 && far_ > near_)) p.fail("farClip", "needs 0 <= nearClip < farClip");
        toWorld_ = p.getTransform("toWorld", Transform());
        tanHalf_ = std::tan(degToRad(fov_) * 0.5f);
        aspect_ = float(width_) / float(height_);
        origin_ = toWorld_.point(Point3f(0, 0, 0));
        rays_ = {1.0f / float(width_),
                 1.0f / float(height_),
                 tanHalf_,
                 tanHalf_ / aspect_,
                 near_,
                 far_,
                 false,
                 {},
                 {}};
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) rays_.m[r][c] = toWorld_.matrix().m[size_t(r)][size_t(c)];
        for (int a = 0; a < 3; ++a) rays_.origin[a] = origin_[a];
    }

    // One square root and one division per ray: every camera sample makes one.
    Color3f sampleRay(Ray3f& ray, const Point2f& pos, const Point2f&) const override {
        float u = pos.x * rays_.invWidth, v = pos.y * rays_.invHeight;
        float x = convention_ == CameraConvention::Nori2015 ? 2 * u - 1 : 1 - 2 * u;
        Vector3f dCam(x * tanHalf_, (1 - 2 * v) * rays_.tanHalfY, 1.0f);
        // Depth z along the ray lies at z |dCam| once its direction is normalised.
        const float len = norm(dCam);
        ray.o = origin_;
        ray.d = normalize(toWorld_.vector(dCam));
        ray.mint = near_ * len;
        ray.maxt = far_ * len;
        return Color3f(1.0f);
    }

    bool sampleRays(const CameraRayLanes& lanes) const override {
        PerspectiveRayParams p = rays_;
        p.mirrored = convention_ == CameraConvention::Nori2015;  // set after construction
        return perspectiveRays(p, lanes);
    }

    bool headerMatrices(std::array<float, 16>& worldToCamera,
                        std::array<float, 16>& worldToNdc) const override {
        const auto& w2c = toWorld_.inverseMatrix().m;
        // sampleRay's film mapping inverted: u = (1 - x/z / tanHalf) / 2 (Nori2015:
        // (1 + x/z / tanHalf) / 2) and v = (1 - y/z · aspect / tanHalf) / 2, with the depth
        // between the clip planes in [0, 1].
        const float f = far_, n = near_;
        const float sx = convention_ == CameraConvention::Nori2015 ? 0.5f : -0.5f;
        const float proj[4][4] = {{sx / tanHalf_, 0, 0.5f, 0},
                                  {0, -0.5f * aspect_ / tanHalf_, 0.5f, 0},
                                  {0, 0, f / (f - n), -f * n / (f - n)},
                                  {0, 0, 1, 0}};
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) {
                double sum = 0;
                for (int k = 0; k < 4; ++k) sum += double(proj[r][k]) * w2c[k][c];
                worldToCamera[size_t(r) * 4 + size_t(c)] = float(w2c[r][c]);
                worldToNdc[size_t(r) * 4 + size_t(c)] = float(sum);
            }
        return true;
    }

private:
    float fov_, near_, far_, tanHalf_, aspect_;
    PerspectiveRayParams rays_;  // the film scale factors sampleRay and sampleRays use
    Transform toWorld_;
    Point3f origin_;
};

TESSERA_REGISTER_CLASS(Perspective, "perspective");

}  // namespace tessera
