// Writes the seed inputs that exist only in memory: tiles as workers encode them
// (OUT/tile_exr/) and serialized JobSpecs naming the fuzzer's blobs (OUT/jobspec/).
// Usage: fuzz_seeds OUT
#include <filesystem>
#include <fstream>
#include <iostream>

#include "fuzz_blobs.h"
#include "tessera/digest.h"
#include "tessera/farm/common.h"
#include "tessera/v1/client.pb.h"
#include "tessera/weighted_tile.h"

using namespace tessera;
namespace fs = std::filesystem;

static void write(const fs::path& p, const std::string& bytes) {
    std::ofstream(p, std::ios::binary) << bytes;
}

int main(int argc, char** argv) {
    if (argc != 2) {
        std::cerr << "usage: fuzz_seeds OUT\n";
        return 2;
    }
    fs::path out = argv[1];
    fs::create_directories(out / "tile_exr");
    fs::create_directories(out / "jobspec");
    fs::create_directories(out / "complete");

    struct T {
        Rect tile;
        int border, w, h;
        uint64_t b, e;
    };
    const T tiles[] = {{{0, 0, 4, 4}, 0, 4, 4, 0, 1},
                       {{4, 0, 8, 4}, 1, 8, 8, 2, 6},
                       {{0, 0, 1, 1}, 2, 3, 2, 0, 16},
                       {{16, 16, 32, 24}, 2, 40, 30, 7, 8}};
    int i = 0;
    for (const T& s : tiles) {
        WeightedTile t;
        t.allocate(s.tile, s.border, s.w, s.h);
        t.sampleBegin = s.b;
        t.sampleEnd = s.e;
        t.invalidSamples = uint64_t(i);
        for (size_t k = 0; k < t.rgbw.size(); ++k) t.rgbw[k] = float(k % 7) * 0.25f;
        for (size_t k = 0; k < t.count.size(); ++k) t.count[k] = uint32_t(s.e - s.b);
        // Both encodings: uncompressed tiles are read by the project's own reader, the
        // others by OpenEXR.
        write(out / "tile_exr" / ("tile" + std::to_string(i) + ".exr"), encodeTileExr(t));
        write(out / "tile_exr" / ("plain" + std::to_string(i++) + ".exr"),
              encodeTileExr(t, TileCompression::None));
    }

    const auto& blobs = fuzzing::seedBlobs();
    auto spec = [&](int w, int h, uint64_t spp, int tile, uint64_t passSpp, double target) {
        v1::JobSpec s;
        s.set_name("seed");
        auto* m = s.mutable_manifest();
        m->mutable_scene()->set_path("scene.xml");
        *m->mutable_scene()->mutable_digest() = farm::toProto(digestOf(blobs[0]));
        auto* f = m->add_files();
        f->set_path("meshes/tri.obj");
        *f->mutable_digest() = farm::toProto(digestOf(blobs[1]));
        s.set_width(w);
        s.set_height(h);
        s.set_spp(spp);
        s.set_seed(3);
        s.set_tile_size(tile);
        s.set_pass_spp(passSpp);
        s.set_integrator_name("normals");
        s.set_target_error(target);
        return s.SerializeAsString();
    };
    write(out / "jobspec" / "plain.bin", spec(64, 32, 4, 32, 1, 0));
    write(out / "jobspec" / "adaptive.bin", spec(16, 16, 64, 8, 4, 0.01));
    write(out / "jobspec" / "defaults.bin", spec(8, 8, 1, 0, 0, 0));
    // fuzz_complete: its job's first units (48x40 image, 16-pixel tiles, border 2, passes of
    // 2 samples) as an honest worker returns them, raw (mode byte 0) and as the bytes its
    // tile builder reads (mode byte 1: zeros pick the honest value everywhere).
    for (int unit = 0; unit < 3; ++unit) {
        WeightedTile t;
        const Rect tile{16 * unit, 0, 16 * unit + 16, 16};
        t.allocate(tile, 2, 48, 40);
        t.sampleBegin = 0;
        t.sampleEnd = 2;
        for (int y = t.region.y0; y < t.region.y1; ++y)
            for (int x = t.region.x0; x < t.region.x1; ++x) {
                size_t k = t.index(x, y);
                bool own = tile.contains(x, y);
                for (int c = 0; c < 3; ++c) t.rgbw[k * 4 + c] = own ? 1.0f : 0.1f;
                t.rgbw[k * 4 + 3] = own ? 2.0f : 0.2f;
                t.count[k] = own ? 2 : 0;
            }
        std::string raw = encodeTileExr(t, unit % 2 ? TileCompression::None : TileCompression::Zip);
        raw.insert(raw.begin(), '\0');
        write(out / "complete" / ("raw" + std::to_string(unit) + ".bin"), raw);
    }
    std::string built(4097, '\0');
    built[0] = '\1';
    write(out / "complete" / "built.bin", built);
    std::cout << "seeds in " << out.string() << "\n";
    return 0;
}
