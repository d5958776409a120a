/* The part of Embree 4's public C API that bench/embree_trace.c uses, declared by hand because
 * the `embreex` wheel ships libembree4 without its headers. Types, enum values and signatures
 * follow Embree 4.4's documentation (rtcIntersect1/8/16 take RTCIntersectArguments instead of
 * Embree 3's context). The hit structures carry `instPrimID`, which only some builds write:
 * declaring it makes room for it either way. For comparison only: not part of gonio. */
#ifndef GONIO_BENCH_EMBREE4_API_H
#define GONIO_BENCH_EMBREE4_API_H

#include <stddef.h>

typedef struct RTCDeviceTy *RTCDevice;
typedef struct RTCSceneTy *RTCScene;
typedef struct RTCGeometryTy *RTCGeometry;

enum RTCGeometryType { RTC_GEOMETRY_TYPE_TRIANGLE = 0 };
enum RTCBufferType { RTC_BUFFER_TYPE_INDEX = 0, RTC_BUFFER_TYPE_VERTEX = 1 };
enum RTCFormat { RTC_FORMAT_UINT3 = 0x5003, RTC_FORMAT_FLOAT3 = 0x9003 };
enum RTCBuildQuality { RTC_BUILD_QUALITY_HIGH = 2 };
enum RTCRayQueryFlags { RTC_RAY_QUERY_FLAG_COHERENT = 1 << 16 };
enum RTCFeatureFlags { RTC_FEATURE_FLAG_ALL = (int)0xffffffff };
#define RTC_INVALID_GEOMETRY_ID ((unsigned)-1)

struct RTCIntersectArguments {
    enum RTCRayQueryFlags flags;
    enum RTCFeatureFlags feature_mask;
    void *context; /* NULL: the library's default query context */
    void *filter;
    void *intersect;
    float minWidthDistanceFactor; /* read only by builds with minimal width */
};

struct __attribute__((aligned(16))) RTCRay {
    float org_x, org_y, org_z, tnear, dir_x, dir_y, dir_z, time, tfar;
    unsigned mask, id, flags;
};
struct __attribute__((aligned(16))) RTCHit {
    float Ng_x, Ng_y, Ng_z, u, v;
    unsigned primID, geomID, instID[1], instPrimID[1];
};
struct RTCRayHit {
    struct RTCRay ray;
    struct RTCHit hit;
};

#define GONIO_EMBREE4_PACKET(N, ALIGN)                                                           \
    struct __attribute__((aligned(ALIGN))) RTCRay##N {                                           \
        float org_x[N], org_y[N], org_z[N], tnear[N], dir_x[N], dir_y[N], dir_z[N], time[N];     \
        float tfar[N];                                                                           \
        unsigned mask[N], id[N], flags[N];                                                       \
    };                                                                                           \
    struct __attribute__((aligned(ALIGN))) RTCHit##N {                                           \
        float Ng_x[N], Ng_y[N], Ng_z[N], u[N], v[N];                                             \
        unsigned primID[N], geomID[N], instID[1][N], instPrimID[1][N];                           \
    };                                                                                           \
    struct RTCRayHit##N {                                                                        \
        struct RTCRay##N ray;                                                                    \
        struct RTCHit##N hit;                                                                    \
    };                                                                                           \
    void rtcIntersect##N(const int *valid, RTCScene scene, struct RTCRayHit##N *rayhit,          \
                         struct RTCIntersectArguments *args);
GONIO_EMBREE4_PACKET(8, 32)
GONIO_EMBREE4_PACKET(16, 64)

RTCDevice rtcNewDevice(const char *config);
void rtcReleaseDevice(RTCDevice device);
RTCScene rtcNewScene(RTCDevice device);
void rtcSetSceneBuildQuality(RTCScene scene, enum RTCBuildQuality quality);
void rtcCommitScene(RTCScene scene);
void rtcReleaseScene(RTCScene scene);
RTCGeometry rtcNewGeometry(RTCDevice device, enum RTCGeometryType type);
void *rtcSetNewGeometryBuffer(RTCGeometry geometry, enum RTCBufferType type, unsigned slot,
                              enum RTCFormat format, size_t byteStride, size_t itemCount);
void rtcCommitGeometry(RTCGeometry geometry);
unsigned rtcAttachGeometry(RTCScene scene, RTCGeometry geometry);
void rtcReleaseGeometry(RTCGeometry geometry);
void rtcIntersect1(RTCScene scene, struct RTCRayHit *rayhit, struct RTCIntersectArguments *args);
/* NULL arguments: the default (incoherent) query. A ray found occluded gets tfar = -inf. */
void rtcOccluded1(RTCScene scene, struct RTCRay *ray, void *args);

#endif
