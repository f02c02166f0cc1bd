/* Counts the rays Mitsuba 3 hands to Embree: preloaded into a Mitsuba process, it wraps the
 * packet and single-ray calls of the Embree that Mitsuba's wheel bundles (its symbols live in
 * namespace mitsuba) and, when the process exits, prints the active lanes of every call
 * (valid[k] == -1) and the number of calls, for closest-hit and shadow rays apart.
 *
 *   gcc -O2 -shared -fPIC -o /tmp/mitsuba_rays.so bench/compare/mitsuba_rays.c -ldl
 *   LD_PRELOAD=/tmp/mitsuba_rays.so .venv/bin/python bench/compare/mitsuba_run.py \
 *       SCENE.mitsuba.xml llvm_ad_rgb --ladder 64
 *
 * (bench/compare.sh sets DRJIT_LIBLLVM_PATH; set it the same way.) Divide by the samples
 * rendered for rays per sample. The calls are forwarded to the bundled library found among
 * the loaded objects, so the render is unchanged. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <link.h>
#include <stdatomic.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

static atomic_ullong intersectRays, intersectCalls, occludedRays, occludedCalls;

static int findEmbree(struct dl_phdr_info* info, size_t size, void* out) {
    (void)size;
    if (strstr(info->dlpi_name, "mitsuba/libembree")) {
        *(void**)out = dlopen(info->dlpi_name, RTLD_NOW | RTLD_NOLOAD);
        return 1;
    }
    return 0;
}

/* Mitsuba's bundled Embree: loaded with its Python module (RTLD_LOCAL), so RTLD_NEXT does
 * not reach it; it is found by path among the loaded objects instead. */
static void* real(const char* name) {
    static void* lib;
    if (!lib) dl_iterate_phdr(findEmbree, &lib);
    void* f = lib ? dlsym(lib, name) : NULL;
    if (!f) {
        fprintf(stderr, "mitsuba_rays: %s not found in Mitsuba's Embree\n", name);
        _exit(2);
    }
    return f;
}

#define PACKET(NAME, WIDTH, RAYS, CALLS)                                          \
    void NAME(const int* valid, void* scene, void* ctx, void* rays) {             \
        static void (*f)(const int*, void*, void*, void*);                        \
        if (!f) f = (void (*)(const int*, void*, void*, void*))real(#NAME);       \
        unsigned long long active = 0;                                            \
        for (int k = 0; k < WIDTH; ++k) active += valid[k] == -1;                 \
        atomic_fetch_add(&RAYS, active);                                          \
        atomic_fetch_add(&CALLS, 1);                                              \
        f(valid, scene, ctx, rays);                                               \
    }
#define SINGLE(NAME, RAYS, CALLS)                                                 \
    void NAME(void* scene, void* ctx, void* ray) {                                \
        static void (*f)(void*, void*, void*);                                    \
        if (!f) f = (void (*)(void*, void*, void*))real(#NAME);                   \
        atomic_fetch_add(&RAYS, 1);                                               \
        atomic_fetch_add(&CALLS, 1);                                              \
        f(scene, ctx, ray);                                                       \
    }

PACKET(_ZN7mitsuba14rtcIntersect16EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_11RTCRayHit16E,
       16, intersectRays, intersectCalls)
PACKET(_ZN7mitsuba13rtcIntersect8EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_10RTCRayHit8E,
       8, intersectRays, intersectCalls)
PACKET(_ZN7mitsuba13rtcIntersect4EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_10RTCRayHit4E,
       4, intersectRays, intersectCalls)
PACKET(_ZN7mitsuba13rtcOccluded16EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_8RTCRay16E,
       16, occludedRays, occludedCalls)
PACKET(_ZN7mitsuba12rtcOccluded8EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_7RTCRay8E, 8,
       occludedRays, occludedCalls)
PACKET(_ZN7mitsuba12rtcOccluded4EPKiPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_7RTCRay4E, 4,
       occludedRays, occludedCalls)
SINGLE(_ZN7mitsuba13rtcIntersect1EPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_9RTCRayHitE,
       intersectRays, intersectCalls)
SINGLE(_ZN7mitsuba12rtcOccluded1EPNS_10RTCSceneTyEPNS_19RTCIntersectContextEPNS_6RTCRayE,
       occludedRays, occludedCalls)

__attribute__((destructor)) static void report(void) {
    fprintf(stderr,
            "mitsuba_rays: closest-hit rays %llu in %llu calls, shadow rays %llu in %llu calls\n",
            (unsigned long long)intersectRays, (unsigned long long)intersectCalls,
            (unsigned long long)occludedRays, (unsigned long long)occludedCalls);
}
