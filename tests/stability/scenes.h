// Scene generators of the suite (written into the work folder, loaded through the parser).
#pragma once

#include <string>

#include "harness.h"

namespace stab {

// A Cornell-like box: unit cube open at +z, white floor/ceiling/back, red left, green right
// wall, a rotated block, and a 0.3 x 0.3 area light 0.01 below the ceiling; camera outside
// the opening. Every vertex (and the camera) is mapped by p * scale + translate.
struct BoxOptions {
    float scale = 1;
    Vector3f translate{0, 0, 0};
    bool flipWinding = false;  // reverse every triangle...
    bool normals = false;      // ...and/or give vertex normals facing into the room
    float sphereIOR = 0;       // > 0: a dielectric sphere of this intIOR on the floor
    std::string integrator = "direct_mis";
    int size = 32, spp = 256;
};
std::string cornellBox(const std::string& name, const BoxOptions& o);

// UV sphere (48 x 24 segments), outward winding.
MeshData uvSphere(Point3f center, float radius);

// Axis-aligned quad helpers: a cube with outward (or inward) winding, rotated about y.
MeshData cube(Point3f center, Vector3f half, float rotYDeg, bool inward = false);

std::string meshXml(const std::string& file, const std::string& bsdf,
                    const std::string& emitter = "");
// The <integrator> of plugin `name` for a case: path_guided keeps its guide whatever it gains
// (minGain 0), so that its cases run the guided paths rather than path_mis's.
std::string integratorXml(const std::string& name);
std::string sceneXml(const std::string& integrator, int spp, const std::string& camera,
                     const std::string& body);
std::string cameraXml(Point3f origin, Point3f target, Vector3f up, float fov, int w, int h,
                      float nearClip, float farClip);
std::string diffuse(float albedo);
std::string diffuseRGB(Vector3f albedo);
std::string areaLight(float radiance);

}  // namespace stab
