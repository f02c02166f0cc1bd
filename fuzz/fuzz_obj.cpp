// OBJ loader, through the `obj` plugin as a scene builds it: the input is written to a file
// (the loader reads files) and loaded with an identity transform. Only tessera::Error may
// come out.
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "tessera/error.h"
#include "tessera/render/scene/object.h"
#include "tessera/render/scene/proplist.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    static const std::string dir = [] {
        const char* t = std::getenv("TMPDIR");
        std::string d =
            std::string(t ? t : "/tmp") + "/tessera-fuzz-obj-" + std::to_string(::getpid());
        ::mkdir(d.c_str(), 0700);
        return d;
    }();
    {
        std::ofstream out(dir + "/m.obj", std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
    }
    tessera::PropertyList p;
    p.setBaseDir(dir);
    p.setString("filename", "m.obj", tessera::SourceLoc{"fuzz.xml", 1, 1});
    try {
        tessera::ObjectFactory::create("mesh/obj", p);
    } catch (const tessera::Error&) {
    }
    return 0;
}
