/* Embree 3 shadow-ray throughput on rays dumped by `ray_throughput --dump DIR`:
 * rtcOccluded1 per ray, single thread, best of 3. Build: see bench/ray_throughput.sh. */
#include <embree3/rtcore.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

static void *slurp(const char *path, size_t *len) {
  FILE *f = fopen(path, "rb");
  if (!f) { perror(path); exit(1); }
  fseek(f, 0, SEEK_END);
  *len = ftell(f);
  fseek(f, 0, SEEK_SET);
  void *b = malloc(*len);
  if (fread(b, 1, *len, f) != *len) { perror(path); exit(1); }
  fclose(f);
  return b;
}

int main(int argc, char **argv) {
  if (argc < 2) { fprintf(stderr, "usage: shadow_rays DIR\n"); return 2; }
  char path[4096];
  size_t len;
  snprintf(path, sizeof path, "%s/mesh.bin", argv[1]);
  unsigned char *mesh = slurp(path, &len);
  unsigned long long ntri = *(unsigned long long *)mesh;
  float *verts = (float *)(mesh + 8);
  snprintf(path, sizeof path, "%s/rays.bin", argv[1]);
  float *rays = slurp(path, &len);
  size_t nray = len / (8 * sizeof(float));

  RTCDevice dev = rtcNewDevice("threads=1");
  RTCScene scene = rtcNewScene(dev);
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
  RTCGeometry geom = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
  float *vb = rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), 3 * ntri);
  unsigned *ib = rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), ntri);
  for (size_t i = 0; i < 9 * ntri; i++) vb[i] = verts[i];
  for (size_t i = 0; i < 3 * ntri; i++) ib[i] = (unsigned)i;
  rtcCommitGeometry(geom);
  rtcAttachGeometry(scene, geom);
  rtcReleaseGeometry(geom);
  double t0 = now();
  rtcCommitScene(scene);
  double build = now() - t0;

  struct RTCIntersectContext ctx;
  double best = 1e30;
  size_t occluded = 0;
  for (int rep = 0; rep < 3; rep++) {
    occluded = 0;
    double t = now();
    for (size_t i = 0; i < nray; i++) {
      const float *r = rays + 8 * i;
      struct RTCRay ray;
      ray.org_x = r[0]; ray.org_y = r[1]; ray.org_z = r[2];
      ray.dir_x = r[3]; ray.dir_y = r[4]; ray.dir_z = r[5];
      ray.tnear = r[6]; ray.tfar = r[7];
      ray.time = 0; ray.mask = -1; ray.id = 0; ray.flags = 0;
      rtcInitIntersectContext(&ctx);
      rtcOccluded1(scene, &ctx, &ray);
      occluded += ray.tfar < 0;
    }
    double dt = now() - t;
    if (dt < best) best = dt;
  }
  printf("{\"tracer\": \"embree3-occluded1\", \"rays\": %zu, \"occluded\": %zu, \"seconds\": %.6f, \"mrays_per_s\": %.3f, \"build_seconds\": %.3f}\n",
         nray, occluded, best, nray / best / 1e6, build);
  rtcReleaseScene(scene);
  rtcReleaseDevice(dev);
  return 0;
}
