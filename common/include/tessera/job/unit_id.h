// A unit of a job is one pass over one tile. Units are numbered pass-major
// (index = pass * tiles + tile), so that the plain index order of a uniform job is the
// order passes complete in; UnitId is the same unit spelled out.
#pragma once

#include <cstdint>

namespace tessera::job {

struct UnitId {
    uint32_t tile = 0, pass = 0;

    static UnitId of(uint32_t index, uint32_t tiles) { return {index % tiles, index / tiles}; }
    uint32_t index(uint32_t tiles) const { return pass * tiles + tile; }
    friend bool operator==(const UnitId&, const UnitId&) = default;
};

}  // namespace tessera::job
