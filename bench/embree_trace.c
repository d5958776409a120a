/* Embree 3 or 4 primary-ray throughput on the mesh `gonio bench trace --dump-mesh` writes, with
 * the same camera and rays as `gonio bench trace` (camera at (0,−3,0) looking at the origin, z up,
 * 60° vertical field of view, pixel centres; packets of 16 / 8 from 4×4 / 4×2 pixel blocks).
 * Single thread. Build for Embree 3: gcc -O2 -o embree_trace embree_trace.c -lembree3 -lm
 * For Embree 4 (the `embreex` wheel's libembree4, which ships without headers):
 * gcc -O2 -DEMBREE4 -o embree4_trace embree_trace.c PATH/libembree4-*.so.4 -Wl,-rpath,DIR -lm
 * Usage: embree_trace MESH.bin RESOLUTION REPS  → prints JSON lines. For comparison only: not
 * part of gonio. */
#ifdef EMBREE4
#include "embree4_api.h"
#define EMBREE "embree4"
/* Embree 4 takes the coherence hint in its per-call arguments (no context). */
#define INTERSECT1(scene, rh) rtcIntersect1(scene, rh, NULL)
#define INTERSECTN(FN, valid, scene, rh)                                                         \
    do {                                                                                         \
        struct RTCIntersectArguments args = {RTC_RAY_QUERY_FLAG_COHERENT, RTC_FEATURE_FLAG_ALL,  \
                                             NULL, NULL, NULL, 0.0f};                            \
        FN(valid, scene, rh, &args);                                                             \
    } while (0)
#else
#include <embree3/rtcore.h>
#define EMBREE "embree3"
#define INTERSECT1(scene, rh)                                                                    \
    do {                                                                                         \
        struct RTCIntersectContext ctx;                                                          \
        rtcInitIntersectContext(&ctx);                                                           \
        rtcIntersect1(scene, &ctx, rh);                                                          \
    } while (0)
#define INTERSECTN(FN, valid, scene, rh)                                                         \
    do {                                                                                         \
        struct RTCIntersectContext ctx;                                                          \
        rtcInitIntersectContext(&ctx);                                                           \
        ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;                                         \
        FN(valid, scene, &ctx, rh);                                                              \
    } while (0)
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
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

int main(int argc, char **argv) {
    if (argc < 4) { fprintf(stderr, "usage: %s MESH.bin RES REPS\n", argv[0]); return 2; }
    FILE *f = fopen(argv[1], "rb");
    if (!f) { perror(argv[1]); return 1; }
    fseek(f, 0, SEEK_END);
    long bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    long ntri = bytes / 36;
    float *tri = malloc(bytes);
    if (fread(tri, 1, bytes, f) != (size_t)bytes) { fprintf(stderr, "short read\n"); return 1; }
    fclose(f);
    int res = atoi(argv[2]), reps = atoi(argv[3]);
    RTCDevice dev = rtcNewDevice("threads=1");
    RTCScene scene = rtcNewScene(dev);
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
    RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
    float *vb = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), ntri * 3);
    unsigned *ib = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), ntri);
    for (long i = 0; i < ntri * 9; i++) vb[i] = tri[i];
    for (long i = 0; i < ntri * 3; i++) ib[i] = (unsigned)i;
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene);
    const char *names[3] = {EMBREE "-rtcIntersect1", EMBREE "-rtcIntersect8", EMBREE "-rtcIntersect16"};
    for (int mode = 0; mode < 3; mode++) {
        double *t = malloc(sizeof(double) * reps);
        long hits = 0;
        for (int r = 0; r <= reps; r++) {
            hits = 0;
            double t0 = now();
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
            if (r > 0) t[r - 1] = now() - t0; /* the first run warms up */
        }
        qsort(t, reps, sizeof(double), cmp);
        double med = t[reps / 2];
        printf("{\"impl\": \"%s\", \"threads\": 1, \"mrays_per_s\": %.3f, \"seconds\": %.4f, \"hit_fraction\": %.4f, \"triangles\": %ld}\n",
               names[mode], (double)res * res / med / 1e6, med,
               (double)hits / ((double)res * res), ntri);
        free(t);
    }
    rtcReleaseScene(scene);
    rtcReleaseDevice(dev);
    return 0;
}
