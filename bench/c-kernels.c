// Hand-written AVX-512 C kernels, the same-run peers of gonio's fast acos, 13-knot cell search
// and coherent 4D RGB evaluation (issue 12). Not part of the product: a measuring stick. Same
// inputs as `cputime acos|search|4d fast` (crates/brdf/examples/cputime.rs): the criterion
// bench's values, timed the same way (thread CPU time, one-second loops, median of five), with
// a checksum or a comparison against gonio's results to show equal work.
//
//   gcc -O3 -march=native -ffp-contract=off -o /tmp/c-kernels bench/c-kernels.c -lm
//   /tmp/c-kernels acos|count|bisect
//   cputime dump4d /tmp/t4.bin && /tmp/c-kernels 4d /tmp/t4.bin
#include <immintrin.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#define N 16384

static uint64_t seed;
static float lcg(void) {
    seed = seed * 6364136223846793005ULL + 1442695040888963407ULL;
    return (float)(seed >> 40) / (float)(1 << 24);
}

static double cpu_seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return t.tv_sec + t.tv_nsec * 1e-9;
}

static float xs[N], out[N];
static int32_t idx_out[N];

// gonio's fast acos, operation for operation: |x| clamped to 1, the A&S 4-term polynomial
// (halved), sqrt(1 - |x|) from rsqrt14 and one Newton step, then π − r for negative x.
static void acos16(void) {
    const __m512 one = _mm512_set1_ps(1.0f), three = _mm512_set1_ps(3.0f);
    const __m512 c0 = _mm512_set1_ps(1.5707288f * 0.5f), c1 = _mm512_set1_ps(-0.2121144f * 0.5f);
    const __m512 c2 = _mm512_set1_ps(0.074261f * 0.5f), c3 = _mm512_set1_ps(-0.0187293f * 0.5f);
    const __m512 tiny = _mm512_set1_ps(7.888609e-31f), pi = _mm512_set1_ps(3.14159265f);
    for (int i = 0; i < N; i += 16) {
        __m512 x = _mm512_loadu_ps(xs + i);
        __m512 a = _mm512_min_ps(one, _mm512_abs_ps(x));
        __m512 d = _mm512_max_ps(tiny, _mm512_sub_ps(one, a));
        __m512 h = _mm512_fmadd_ps(_mm512_fmadd_ps(_mm512_fmadd_ps(c3, a, c2), a, c1), a, c0);
        __m512 y = _mm512_rsqrt14_ps(d);
        __m512 r = _mm512_mul_ps(d, y);
        r = _mm512_mul_ps(_mm512_mul_ps(r, h), _mm512_sub_ps(three, _mm512_mul_ps(r, y)));
        __mmask16 neg = _mm512_cmp_ps_mask(x, _mm512_setzero_ps(), _CMP_LT_OQ);
        _mm512_storeu_ps(out + i, _mm512_mask_sub_ps(r, neg, pi, r));
    }
}

// The 13-knot quadratic θ axis of the criterion bench: knots π (k/12)², clamped.
static float knots[16], inv_step[16];

// Cell index by counting the 11 interior knots ≤ x (broadcast knots), then the weight from
// two register lookups.
static void count16(void) {
    const __m512 k = _mm512_loadu_ps(knots), inv = _mm512_loadu_ps(inv_step);
    const __m512 lo_k = _mm512_set1_ps(knots[0]), hi_k = _mm512_set1_ps(knots[12]);
    const __m512 zero = _mm512_setzero_ps(), one = _mm512_set1_ps(1.0f);
    for (int i = 0; i < N; i += 16) {
        __m512 x = _mm512_min_ps(_mm512_max_ps(_mm512_loadu_ps(xs + i), lo_k), hi_k);
        __m512i c = _mm512_setzero_si512();
        for (int j = 1; j < 12; j++) {
            __mmask16 ge = _mm512_cmp_ps_mask(x, _mm512_set1_ps(knots[j]), _CMP_GE_OQ);
            c = _mm512_mask_sub_epi32(c, ge, c, _mm512_set1_epi32(-1));
        }
        __m512 lo = _mm512_permutexvar_ps(c, k), s = _mm512_permutexvar_ps(c, inv);
        __m512 w = _mm512_mul_ps(_mm512_sub_ps(x, lo), s);
        _mm512_storeu_si512(idx_out + i, c);
        _mm512_storeu_ps(out + i, _mm512_min_ps(_mm512_max_ps(w, zero), one));
    }
}

// Cell index by a branch-free binary search over the knots held in one register: four
// permute-compare steps (cells 0..11 need four halvings), then the weight as above.
static void bisect16(void) {
    const __m512 k = _mm512_loadu_ps(knots), inv = _mm512_loadu_ps(inv_step);
    // The search's copy ends at the last interior knot: the last knot is never a cell start.
    const __m512 kb = _mm512_mask_mov_ps(k, 0xf000, _mm512_set1_ps(INFINITY));
    const __m512 lo_k = _mm512_set1_ps(knots[0]), hi_k = _mm512_set1_ps(knots[12]);
    const __m512 zero = _mm512_setzero_ps(), one = _mm512_set1_ps(1.0f);
    for (int i = 0; i < N; i += 16) {
        __m512 x = _mm512_min_ps(_mm512_max_ps(_mm512_loadu_ps(xs + i), lo_k), hi_k);
        __m512i c = _mm512_setzero_si512();
        for (int half = 8; half >= 1; half /= 2) {
            __m512i p = _mm512_add_epi32(c, _mm512_set1_epi32(half));
            __mmask16 le = _mm512_cmp_ps_mask(_mm512_permutexvar_ps(p, kb), x, _CMP_LE_OQ);
            c = _mm512_mask_mov_epi32(c, le, p);
        }
        __m512 lo = _mm512_permutexvar_ps(c, k), s = _mm512_permutexvar_ps(c, inv);
        __m512 w = _mm512_mul_ps(_mm512_sub_ps(x, lo), s);
        _mm512_storeu_si512(idx_out + i, c);
        _mm512_storeu_ps(out + i, _mm512_min_ps(_mm512_max_ps(w, zero), one));
    }
}

// Median of five one-second loops of `f` (each call `n` items), ns per item; the least of the
// five into `*least` when given.
static double timed(void (*f)(void), int n, double *least) {
    double ns[5];
    for (int r = 0; r < 5; r++) {
        double start = cpu_seconds();
        long calls = 0;
        while (cpu_seconds() - start < 1.0) {
            for (int j = 0; j < 50; j++) f();
            calls += 50;
        }
        ns[r] = (cpu_seconds() - start) * 1e9 / ((double)calls * n);
    }
    for (int a = 0; a < 5; a++)
        for (int b = a + 1; b < 5; b++)
            if (ns[b] < ns[a]) { double t = ns[a]; ns[a] = ns[b]; ns[b] = t; }
    if (least) *least = ns[0];
    return ns[2];
}

#include "c-kernels-4d.h"

int main(int argc, char **argv) {
    const char *mode = argc > 1 ? argv[1] : "acos";
    if (!strcmp(mode, "4d")) return main_4d(argc > 2 ? argv[2] : "/tmp/t4.bin");
    if (!strcmp(mode, "acos")) {
        seed = 1;
        for (int i = 0; i < N; i++) xs[i] = lcg() * 2.0f - 1.0f;
        double ns = timed(acos16, N, NULL);
        double sum = 0;
        for (int i = 0; i < N; i++) sum += out[i];
        printf("C acos: %.4f ns per value (CPU time, median of 5); checksum %.6f\n", ns, sum);
        return 0;
    }
    for (int j = 0; j < 16; j++) {
        knots[j] = j < 13 ? (float)(M_PI * pow(j / 12.0, 2)) : INFINITY;
    }
    for (int j = 0; j < 12; j++) inv_step[j] = (float)(1.0 / ((double)knots[j + 1] - (double)knots[j]));
    seed = 2;
    for (int i = 0; i < N; i++) xs[i] = lcg() * 3.3f - 0.05f;
    void (*f)(void) = !strcmp(mode, "count") ? count16 : bisect16;
    double ns = timed(f, N, NULL);
    double sum = 0;
    long isum = 0;
    for (int i = 0; i < N; i++) sum += out[i], isum += idx_out[i];
    printf("C search (%s): %.4f ns per value (CPU time, median of 5); checksum %.6f, %ld\n", mode,
           ns, sum, isum);
    return 0;
}
