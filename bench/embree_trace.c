/* Embree 3 or 4 primary-ray throughput on the mesh `gonio bench trace --dump-mesh` writes, with
 * the same camera and rays as `gonio bench trace` (camera at (0,−3,0) looking at the origin, z up,
 * 60° vertical field of view, pixel centres; packets of 16 / 8 from 4×4 / 4×2 pixel blocks).
 * With --incoherent, the incoherent rays `gonio bench trace --dump-incoherent` writes (the
 * path-traced frame's second segments, on that frame's scene), closest and any hit, one ray at
 * a time and (closest hit) in packets of 8 of consecutive rays without the coherent flag.
 * Single thread. Build for Embree 3: gcc -O2 -o embree_trace embree_trace.c -lembree3 -lm
 * For Embree 4 (the `embreex` wheel's libembree4, which ships without headers):
 * gcc -O2 -DEMBREE4 -o embree4_trace embree_trace.c PATH/libembree4-*.so.4 -Wl,-rpath,DIR -lm
 * Usage: embree_trace MESH.bin RESOLUTION REPS, or embree_trace --incoherent RAYS.bin REPS
 * → prints JSON lines. For comparison only: not part of gonio. */
#ifdef EMBREE4
#include "embree4_api.h"
#define EMBREE "embree4"
/* Embree 4 takes the coherence hint in its per-call arguments (no context). */
#define INTERSECT1(scene, rh) rtcIntersect1(scene, rh, NULL)
#define OCCLUDED1(scene, r) rtcOccluded1(scene, r, NULL)
#define INTERSECT8_INCOHERENT(valid, scene, rh) rtcIntersect8(valid, scene, rh, NULL)
#define INTERSECTN(FN, valid, scene, rh)                                                         \
    do {                                                                                         \
        struct RTCIntersectArguments args = {RTC_RAY_QUERY_FLAG_COHERENT, RTC_FEATURE_FLAG_ALL,  \
                                             NULL, NULL, NULL, 0.0f};                            \
        FN(valid, scene, rh, &args);                                                             \
    } while (0)
#else
#include <embree3/rtcore.h>
#define EMBREE "embree3"
/* Embree 3's calls take a context, named `ctx` in CALL: the default one, with FLAGS. */
#define WITH_CONTEXT(FLAGS, CALL)                                                                \
    do {                                                                                         \
        struct RTCIntersectContext ctx;                                                          \
        rtcInitIntersectContext(&ctx);                                                           \
        ctx.flags = FLAGS;                                                                       \
        CALL;                                                                                    \
    } while (0)
#define INCOHERENT RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT
#define INTERSECT1(scene, rh) WITH_CONTEXT(INCOHERENT, rtcIntersect1(scene, &ctx, rh))
#define INTERSECTN(FN, valid, scene, rh)                                                         \
    WITH_CONTEXT(RTC_INTERSECT_CONTEXT_FLAG_COHERENT, FN(valid, scene, &ctx, rh))
#define OCCLUDED1(scene, r) WITH_CONTEXT(INCOHERENT, rtcOccluded1(scene, &ctx, r))
#define INTERSECT8_INCOHERENT(valid, scene, rh)                                                  \
    WITH_CONTEXT(INCOHERENT, rtcIntersect8(valid, scene, &ctx, rh))
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec + t.tv_nsec * 1e-9;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* Into `med`, the median wall time of `reps` runs of the block after one warm-up run. */
#define MEDIAN_OF(reps, med, ...)                                                                \
    do {                                                                                         \
        double *t_ = malloc(sizeof(double) * (reps));                                            \
        for (int r_ = 0; r_ <= (reps); r_++) {                                                   \
            double t0_ = now();                                                                  \
            __VA_ARGS__                                                                          \
            if (r_ > 0) t_[r_ - 1] = now() - t0_;                                                \
        }                                                                                        \
        qsort(t_, (reps), sizeof(double), cmp);                                                  \
        (med) = t_[(reps) / 2];                                                                  \
        free(t_);                                                                                \
    } while (0)

/* The ray through pixel (x, y): the same formula as gonio's Camera::ray. */
static void ray(int res, float x, float y, float *d) {
    float th = tanf(30.0f * 3.14159265f / 180.0f);
    float sx = (2.0f * x / res - 1.0f) * th, sy = (1.0f - 2.0f * y / res) * th;
    /* fwd = +y, right = fwd × up = (1,0,0), up = right × fwd = (0,0,1) */
    float v[3] = {sx, 1.0f, sy};
    float l = sqrtf(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    d[0] = v[0] / l; d[1] = v[1] / l; d[2] = v[2] / l;
}

/* Packets of W rays from 4 × BH pixel blocks (gonio's: 4×4 for 16, 4×2 for 8), coherent flag. */
#define PACKETS(W, BH, HIT, FN)                                                                  \
    do {                                                                                         \
        int valid[W];                                                                            \
        for (int k = 0; k < W; k++) valid[k] = -1;                                               \
        for (int by = 0; by < res; by += BH)                                                     \
            for (int bx = 0; bx < res; bx += 4) {                                                \
                struct HIT rh __attribute__((aligned(64)));                                      \
                for (int k = 0; k < W; k++) {                                                    \
                    float d[3];                                                                  \
                    ray(res, bx + (k % 4) + 0.5f, by + (k / 4) + 0.5f, d);                       \
                    rh.ray.org_x[k] = 0; rh.ray.org_y[k] = -3; rh.ray.org_z[k] = 0;              \
                    rh.ray.dir_x[k] = d[0]; rh.ray.dir_y[k] = d[1]; rh.ray.dir_z[k] = d[2];      \
                    rh.ray.tnear[k] = 0; rh.ray.tfar[k] = INFINITY; rh.ray.mask[k] = -1;         \
                    rh.ray.flags[k] = 0; rh.ray.time[k] = 0;                                     \
                    rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;                                  \
                }                                                                                \
                INTERSECTN(FN, valid, scene, &rh);                                               \
                for (int k = 0; k < W; k++) hits += rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID; \
            }                                                                                    \
    } while (0)

/* The whole of file `path`, its length in *bytes; exits on failure. */
static void *slurp(const char *path, long *bytes) {
    FILE *f = fopen(path, "rb");
    if (!f) { perror(path); exit(1); }
    fseek(f, 0, SEEK_END);
    *bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    void *p = malloc(*bytes);
    if (fread(p, 1, *bytes, f) != (size_t)*bytes) { fprintf(stderr, "%s: short read\n", path); exit(1); }
    fclose(f);
    return p;
}

#ifndef BUILD_QUALITY
#define BUILD_QUALITY RTC_BUILD_QUALITY_HIGH
#endif

/* A scene of the `ntri` triangles at `tri` (9 floats each), built as Embree builds for quality. */
static RTCScene build(RTCDevice dev, const float *tri, long ntri) {
    RTCScene scene = rtcNewScene(dev);
    /* BUILD_QUALITY: Embree's build quality (HIGH, its best, unless -DBUILD_QUALITY=...). */
    rtcSetSceneBuildQuality(scene, BUILD_QUALITY);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    float *vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), ntri * 3);
    unsigned *ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), ntri);
    for (long i = 0; i < ntri * 9; i++) vb[i] = tri[i];
    for (long i = 0; i < ntri * 3; i++) ib[i] = (unsigned)i;
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
    return scene;
}

/* Ray k of the dump (8 floats: origin, direction, t_min, t_max) into an Embree ray. */
static void load_ray(const float *r, struct RTCRay *ray) {
    ray->org_x = r[0]; ray->org_y = r[1]; ray->org_z = r[2];
    ray->dir_x = r[3]; ray->dir_y = r[4]; ray->dir_z = r[5];
    ray->tnear = r[6]; ray->tfar = r[7];
    ray->mask = -1; ray->flags = 0; ray->time = 0;
}

/* --incoherent: closest hit one by one, closest hit in packets of 8 (incoherent), any hit one
 * by one, each the median of `reps` timed passes over all the rays after one warm-up pass. */
static int incoherent(const char *path, int reps) {
    long bytes;
    unsigned *head = slurp(path, &bytes);
    long ntri = head[0], nray = head[1];
    if (bytes != 8 + ntri * 36 + nray * 32) { fprintf(stderr, "%s: not a ray dump\n", path); return 1; }
    const float *tri = (const float *)(head + 2), *rays = tri + ntri * 9;
    RTCDevice dev = rtcNewDevice("threads=1");
    RTCScene scene = build(dev, tri, ntri);
    const char *names[3] = {EMBREE "-rtcIntersect1", EMBREE "-rtcIntersect8", EMBREE "-rtcOccluded1"};
    const char *query[3] = {"closest hit", "closest hit", "any hit"};
    for (int mode = 0; mode < 3; mode++) {
        long hits = 0;
        double med;
        MEDIAN_OF(reps, med, {
            hits = 0;
            if (mode == 0) {
                for (long k = 0; k < nray; k++) {
                    struct RTCRayHit rh;
                    load_ray(rays + 8 * k, &rh.ray);
                    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                    INTERSECT1(scene, &rh);
                    hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
                }
            } else if (mode == 1) {
                for (long k0 = 0; k0 < nray; k0 += 8) {
                    struct RTCRayHit8 rh __attribute__((aligned(64)));
                    int valid[8];
                    for (int k = 0; k < 8; k++) {
                        valid[k] = k0 + k < nray ? -1 : 0;
                        const float *s = rays + 8 * (k0 + k < nray ? k0 + k : k0);
                        rh.ray.org_x[k] = s[0]; rh.ray.org_y[k] = s[1]; rh.ray.org_z[k] = s[2];
                        rh.ray.dir_x[k] = s[3]; rh.ray.dir_y[k] = s[4]; rh.ray.dir_z[k] = s[5];
                        rh.ray.tnear[k] = s[6]; rh.ray.tfar[k] = s[7]; rh.ray.mask[k] = -1;
                        rh.ray.flags[k] = 0; rh.ray.time[k] = 0;
                        rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
                    }
                    INTERSECT8_INCOHERENT(valid, scene, &rh);
                    for (int k = 0; k < 8; k++) hits += valid[k] && rh.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
                }
            } else {
                for (long k = 0; k < nray; k++) {
                    struct RTCRay ray;
                    load_ray(rays + 8 * k, &ray);
                    OCCLUDED1(scene, &ray);
                    hits += ray.tfar < 0;
                }
            }
        });
        printf("{\"impl\": \"%s\", \"kernel\": \"trace-incoherent\", \"query\": \"%s\", \"threads\": 1, \"mrays_per_s\": %.3f, \"seconds\": %.4f, \"hit_fraction\": %.4f, \"rays\": %ld, \"triangles\": %ld}\n",
               names[mode], query[mode], nray / med / 1e6, med, (double)hits / nray, nray, ntri);
    }
    rtcReleaseScene(scene);
    rtcReleaseDevice(dev);
    return 0;
}

int main(int argc, char **argv) {
    if (argc == 4 && !strcmp(argv[1], "--incoherent")) return incoherent(argv[2], atoi(argv[3]));
    if (argc < 4) { fprintf(stderr, "usage: %s MESH.bin RES REPS | --incoherent RAYS.bin REPS\n", argv[0]); return 2; }
    long bytes;
    float *tri = slurp(argv[1], &bytes);
    long ntri = bytes / 36;
    int res = atoi(argv[2]), reps = atoi(argv[3]);
    RTCDevice dev = rtcNewDevice("threads=1");
    RTCScene scene = build(dev, tri, ntri);
    const char *names[3] = {EMBREE "-rtcIntersect1", EMBREE "-rtcIntersect8", EMBREE "-rtcIntersect16"};
    for (int mode = 0; mode < 3; mode++) {
        long hits = 0;
        double med;
        MEDIAN_OF(reps, med, {
            hits = 0;
            if (mode == 0) {
                for (int y = 0; y < res; y++)
                    for (int x = 0; x < res; x++) {
                        struct RTCRayHit rh;
                        float d[3];
                        ray(res, x + 0.5f, y + 0.5f, d);
                        rh.ray.org_x = 0; rh.ray.org_y = -3; rh.ray.org_z = 0;
                        rh.ray.dir_x = d[0]; rh.ray.dir_y = d[1]; rh.ray.dir_z = d[2];
                        rh.ray.tnear = 0; rh.ray.tfar = INFINITY; rh.ray.mask = -1; rh.ray.flags = 0; rh.ray.time = 0;
                        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
                        INTERSECT1(scene, &rh);
                        hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
                    }
            } else if (mode == 1) {
                PACKETS(8, 2, RTCRayHit8, rtcIntersect8);
            } else {
                PACKETS(16, 4, RTCRayHit16, rtcIntersect16);
            }
        });
        printf("{\"impl\": \"%s\", \"threads\": 1, \"mrays_per_s\": %.3f, \"seconds\": %.4f, \"hit_fraction\": %.4f, \"triangles\": %ld}\n",
               names[mode], (double)res * res / med / 1e6, med,
               (double)hits / ((double)res * res), ntri);
    }
    rtcReleaseScene(scene);
    rtcReleaseDevice(dev);
    return 0;
}
