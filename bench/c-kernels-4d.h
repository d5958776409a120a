// The 4D peer of bench/c-kernels.c: gonio's default table kernel with fast trigonometry on the
// paper's 4D table (17 ψ × 7 σ × 17 φ × 13 θ, RGB), written for exactly that table: its axes'
// kinds are fixed at compile time, the knots sit in registers, no normalisation (the pairs are
// unit), one coherence test, then 48 broadcast corner loads and a lerp tree per channel (or
// gathers). The operations are gonio's, in its order, so the results agree to the bit.
#include <stdlib.h>

static uint32_t hdr[16];
static float *grid[4], *gvals, *pairs[6], *gout, *cout4;
static float inv4[4][32], kreg[4][32], uinv[4];
static int32_t strides[4], corners[16];
static int n4;

static float *read_f(FILE *f, size_t n) {
    float *p = malloc(n * sizeof(float));
    if (fread(p, sizeof(float), n, f) != n) { fprintf(stderr, "short dump file\n"); exit(1); }
    return p;
}

static inline __m512 lookup(const float *k, int len, __m512i idx) {
    if (len <= 16) return _mm512_permutexvar_ps(idx, _mm512_loadu_ps(k));
    return _mm512_permutex2var_ps(_mm512_loadu_ps(k), idx, _mm512_loadu_ps(k + 16));
}

static inline __m512 horner4(__m512 x, const float c[4]) {
    __m512 p = _mm512_set1_ps(c[3]);
    p = _mm512_fmadd_ps(p, x, _mm512_set1_ps(c[2]));
    p = _mm512_fmadd_ps(p, x, _mm512_set1_ps(c[1]));
    return _mm512_fmadd_ps(p, x, _mm512_set1_ps(c[0]));
}

static const float ACOS_H[4] = {1.5707288f * 0.5f, -0.2121144f * 0.5f, 0.074261f * 0.5f,
                                -0.0187293f * 0.5f};
static const float ATAN_F[4] = {0.9992138f, -0.32117494f, 0.14626438f, -0.038986456f};

static inline __m512 acos_f(__m512 x) {
    const __m512 one = _mm512_set1_ps(1.0f);
    __m512 a = _mm512_min_ps(one, _mm512_abs_ps(x));
    __m512 d = _mm512_max_ps(_mm512_set1_ps(7.888609e-31f), _mm512_sub_ps(one, a));
    __m512 h = horner4(a, ACOS_H);
    __m512 y = _mm512_rsqrt14_ps(d);
    __m512 r = _mm512_mul_ps(d, y);
    r = _mm512_mul_ps(_mm512_mul_ps(r, h), _mm512_sub_ps(_mm512_set1_ps(3.0f), _mm512_mul_ps(r, y)));
    __mmask16 neg = _mm512_cmp_ps_mask(x, _mm512_setzero_ps(), _CMP_LT_OQ);
    return _mm512_mask_sub_ps(r, neg, _mm512_set1_ps(3.14159265358979f), r);
}

static inline __m512 atan2_f(__m512 y, __m512 x) {
    __m512 ax = _mm512_abs_ps(x), ay = _mm512_abs_ps(y), zero = _mm512_setzero_ps();
    __m512 mx = _mm512_max_ps(ax, ay), mn = _mm512_min_ps(ax, ay);
    __m512 t = _mm512_maskz_div_ps(_mm512_cmp_ps_mask(mx, zero, _CMP_GT_OQ), mn, mx);
    __m512 a = _mm512_mul_ps(t, horner4(_mm512_mul_ps(t, t), ATAN_F));
    a = _mm512_mask_sub_ps(a, _mm512_cmp_ps_mask(ay, ax, _CMP_GT_OQ), _mm512_set1_ps(1.57079632679f), a);
    a = _mm512_mask_sub_ps(a, _mm512_cmp_ps_mask(x, zero, _CMP_LT_OQ), _mm512_set1_ps(3.14159265358979f), a);
    __m512i sign = _mm512_and_si512(_mm512_castps_si512(y), _mm512_set1_epi32(0x80000000));
    return _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(a), sign));
}

// Periodic axis: wrap into [k0, k0 + 2π) by gonio's operations, then clamp to the grid.
static inline __m512 wrap_clamp(int k, __m512 x, int periodic) {
    if (periodic) {
        const __m512 tau = _mm512_set1_ps(6.28318530717958f), k0 = _mm512_set1_ps(grid[k][0]);
        __m512 t = _mm512_sub_ps(x, k0);
        __m512 fl = _mm512_roundscale_ps(_mm512_mul_ps(t, _mm512_set1_ps(1.0f / 6.28318530717958f)),
                                         _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
        __m512 r = _mm512_sub_ps(t, _mm512_mul_ps(tau, fl));
        r = _mm512_mask_add_ps(r, _mm512_cmp_ps_mask(r, _mm512_setzero_ps(), _CMP_LT_OQ), r, tau);
        r = _mm512_mask_sub_ps(r, _mm512_cmp_ps_mask(r, tau, _CMP_GE_OQ), r, tau);
        x = _mm512_add_ps(k0, r);
    }
    int len = hdr[2 * k + 1];
    return _mm512_min_ps(_mm512_max_ps(x, _mm512_set1_ps(grid[k][0])), _mm512_set1_ps(grid[k][len - 1]));
}

// Uniform axis: the estimate, one correction either way, then the weight.
static inline __m512i uniform(int k, __m512 x, __m512 *w) {
    int len = hdr[2 * k + 1];
    float last = (float)(len - 2);
    __m512 f = _mm512_mul_ps(_mm512_sub_ps(x, _mm512_set1_ps(grid[k][0])), _mm512_set1_ps(uinv[k]));
    __m512i idx = _mm512_cvttps_epi32(_mm512_min_ps(_mm512_max_ps(f, _mm512_setzero_ps()), _mm512_set1_ps(last)));
    __m512 lo = lookup(kreg[k], len, idx);
    __m512 hi = lookup(kreg[k], len, _mm512_add_epi32(idx, _mm512_set1_epi32(1)));
    idx = _mm512_mask_sub_epi32(idx, _mm512_cmp_ps_mask(x, lo, _CMP_LT_OQ), idx, _mm512_set1_epi32(1));
    __mmask16 nl = _mm512_cmp_ps_mask(_mm512_cvtepi32_ps(idx), _mm512_set1_ps(last), _CMP_LT_OQ);
    __mmask16 up = _mm512_mask_cmp_ps_mask(nl, x, hi, _CMP_GE_OQ);
    idx = _mm512_mask_add_epi32(idx, up, idx, _mm512_set1_epi32(1));
    __m512 l2 = lookup(kreg[k], len, idx), iv = lookup(inv4[k], len, idx);
    __m512 ww = _mm512_mul_ps(_mm512_sub_ps(x, l2), iv);
    *w = _mm512_min_ps(_mm512_max_ps(ww, _mm512_setzero_ps()), _mm512_set1_ps(1.0f));
    return idx;
}

// θ: bisection over the 12 cell starts padded with +inf to 16, then the weight.
static inline __m512i theta_cell(__m512 x, __m512 *w) {
    const int k = 3, len = hdr[7];
    __m512 starts = _mm512_loadu_ps(kreg[k]);
    starts = _mm512_mask_mov_ps(starts, (__mmask16)(0xffffu << (len - 1)), _mm512_set1_ps(INFINITY));
    __m512i c = _mm512_setzero_si512();
    for (int half = 8; half >= 1; half /= 2) {
        __m512i p = _mm512_add_epi32(c, _mm512_set1_epi32(half));
        c = _mm512_mask_mov_epi32(c, _mm512_cmp_ps_mask(_mm512_permutexvar_ps(p, starts), x, _CMP_LE_OQ), p);
    }
    __m512 lo = _mm512_permutexvar_ps(c, starts), iv = lookup(inv4[k], len, c);
    __m512 ww = _mm512_mul_ps(_mm512_sub_ps(x, lo), iv);
    *w = _mm512_min_ps(_mm512_max_ps(ww, _mm512_setzero_ps()), _mm512_set1_ps(1.0f));
    return c;
}

static inline __m512 lerp(__m512 a, __m512 b, __m512 w) { return _mm512_fmadd_ps(w, _mm512_sub_ps(b, a), a); }

static inline __m512 blend(__m512 v[16], const __m512 w[4]) {
    for (int c = 0; c < 8; c++) v[c] = lerp(v[2 * c], v[2 * c + 1], w[3]);
    for (int c = 0; c < 4; c++) v[c] = lerp(v[2 * c], v[2 * c + 1], w[2]);
    for (int c = 0; c < 2; c++) v[c] = lerp(v[2 * c], v[2 * c + 1], w[1]);
    return _mm512_max_ps(lerp(v[0], v[1], w[0]), _mm512_setzero_ps());
}

static void eval4d(void) {
    const int nch = 3;
    for (int i = 0; i < n4; i += 16) {
        __m512 wi[3], wo[3];
        for (int a = 0; a < 3; a++) wi[a] = _mm512_loadu_ps(pairs[a] + i), wo[a] = _mm512_loadu_ps(pairs[3 + a] + i);
        __m512 zero = _mm512_setzero_ps(), one = _mm512_set1_ps(1.0f);
        __mmask16 valid = _mm512_cmp_ps_mask(wi[2], zero, _CMP_GT_OQ) & _mm512_cmp_ps_mask(wo[2], zero, _CMP_GT_OQ);
        __m512 rho = _mm512_sqrt_ps(_mm512_fmadd_ps(wi[0], wi[0], _mm512_mul_ps(wi[1], wi[1])));
        __mmask16 hr = _mm512_cmp_ps_mask(rho, zero, _CMP_GT_OQ);
        __m512 inv_rho = _mm512_maskz_div_ps(hr, one, rho);
        __m512 cpsi = _mm512_mask_mul_ps(one, hr, wi[0], inv_rho), spsi = _mm512_mul_ps(wi[1], inv_rho);
        __m512 sigma = acos_f(wi[2]), psi = atan2_f(wi[1], wi[0]);
        __m512 d_r = _mm512_fmadd_ps(wo[2], wi[2], _mm512_sub_ps(zero, _mm512_fmadd_ps(wo[0], wi[0], _mm512_mul_ps(wo[1], wi[1]))));
        __m512 d_1 = _mm512_fmadd_ps(wi[2], _mm512_fmadd_ps(wo[0], cpsi, _mm512_mul_ps(wo[1], spsi)), _mm512_mul_ps(wo[2], rho));
        __m512 d_2 = _mm512_sub_ps(_mm512_mul_ps(wo[1], cpsi), _mm512_mul_ps(wo[0], spsi));
        __m512 theta = acos_f(d_r), phi = atan2_f(d_2, d_1);
        __m512 w[4];
        __m512i i0 = uniform(0, wrap_clamp(0, psi, 1), &w[0]);
        __m512i i1 = uniform(1, wrap_clamp(1, sigma, 0), &w[1]);
        __m512i i2 = uniform(2, wrap_clamp(2, phi, 1), &w[2]);
        __m512i i3 = theta_cell(wrap_clamp(3, theta, 0), &w[3]);
        __m512i base = _mm512_mullo_epi32(i3, _mm512_set1_epi32(strides[3]));
        base = _mm512_add_epi32(base, _mm512_mullo_epi32(i0, _mm512_set1_epi32(strides[0])));
        base = _mm512_add_epi32(base, _mm512_mullo_epi32(i1, _mm512_set1_epi32(strides[1])));
        base = _mm512_add_epi32(base, _mm512_mullo_epi32(i2, _mm512_set1_epi32(strides[2])));
        __m512 res[3];
        if (!valid) {
            for (int ch = 0; ch < nch; ch++) _mm512_storeu_ps(cout4 + ch * n4 + i, zero);
            continue;
        }
        int32_t b[16];
        _mm512_storeu_si512(b, base);
        int first = b[__builtin_ctz(valid)];
        int coherent = _mm512_mask_cmpeq_epi32_mask(valid, base, _mm512_set1_epi32(first)) == valid;
        for (int ch = 0; ch < nch; ch++) {
            __m512 v[16];
            if (coherent) {
                const float *p = gvals + first + ch;
                for (int c = 0; c < 16; c++) v[c] = _mm512_set1_ps(p[corners[c]]);
            } else {
                for (int c = 0; c < 16; c++)
                    v[c] = _mm512_mask_i32gather_ps(zero, valid, _mm512_add_epi32(base, _mm512_set1_epi32(corners[c] + ch)), gvals, 4);
            }
            res[ch] = blend(v, w);
        }
        for (int ch = 0; ch < nch; ch++) _mm512_storeu_ps(cout4 + ch * n4 + i, _mm512_maskz_mov_ps(valid, res[ch]));
    }
}

// The machine's gather limit for the incoherent kernel: 48 gathers (16 corners × 3 channels)
// of 16 lanes per packet from the table, random cells, summed (nothing else).
static int32_t *rand_base;
static float gsink[16];
static void gathers(void) {
    __m512 acc = _mm512_setzero_ps();
    for (int i = 0; i < n4; i += 16) {
        __m512i base = _mm512_loadu_si512(rand_base + i);
        for (int c = 0; c < 16; c++)
            for (int ch = 0; ch < 3; ch++)
                acc = _mm512_add_ps(acc, _mm512_i32gather_ps(_mm512_add_epi32(base, _mm512_set1_epi32(corners[c] + ch)), gvals, 4));
    }
    _mm512_storeu_ps(gsink, acc);
}

static int main_4d(const char *path) {
    FILE *f = fopen(path, "rb");
    if (!f || fread(hdr, 4, 16, f) != 16) { fprintf(stderr, "%s: cannot read (cputime dump4d %s)\n", path, path); return 1; }
    if (hdr[0] != 1 || hdr[2] != 0 || hdr[4] != 1 || hdr[6] != 0 || hdr[12] != 3 || hdr[13] != 0) {
        fprintf(stderr, "%s: not the paper's 4D table this kernel is written for\n", path);
        return 1;
    }
    for (int k = 0; k < 4; k++) strides[k] = hdr[8 + k];
    n4 = hdr[15];
    for (int k = 0; k < 4; k++) {
        int len = hdr[2 * k + 1];
        grid[k] = read_f(f, len);
        for (int j = 0; j < 32; j++) kreg[k][j] = j < len ? grid[k][j] : 0.0f;
        for (int j = 0; j + 1 < len; j++) inv4[k][j] = (float)(1.0 / ((double)grid[k][j + 1] - (double)grid[k][j]));
        uinv[k] = (float)(1.0 / (((double)grid[k][len - 1] - (double)grid[k][0]) / (len - 1)));
    }
    for (int c = 0; c < 16; c++) {
        corners[c] = 0;
        for (int k = 0; k < 4; k++) if (c >> (3 - k) & 1) corners[c] += strides[k];
    }
    gvals = read_f(f, hdr[14]);
    for (int a = 0; a < 6; a++) pairs[a] = read_f(f, n4);
    gout = read_f(f, 3 * n4);
    cout4 = malloc(3 * n4 * sizeof(float));
    eval4d();
    double maxd = 0, sum = 0;
    int differ = 0;
    for (int j = 0; j < 3 * n4; j++) {
        double d = fabs((double)cout4[j] - gout[j]);
        if (d > maxd) maxd = d;
        differ += cout4[j] != gout[j];
        sum += cout4[j];
    }
    double least, med = timed(eval4d, n4, &least);
    if (getenv("GATHERS_ONLY")) {
        rand_base = malloc(n4 * sizeof(int32_t));
        seed = 5;
        int span = (int)hdr[14] - corners[15] - 3;
        for (int j = 0; j < n4; j++) rand_base[j] = (int)(lcg() * span) / 3 * 3;
        double g = timed(gathers, n4, NULL);
        printf("C gathers alone: %.2f ns per evaluation (48 gathered values per lane; sink %g)\n", g, (double)gsink[0]);
    }
    printf("C 4D, fast trig: %.2f ns per evaluation (CPU time, median of 5; least %.2f); "
           "checksum %.4f; %d of %d values differ from gonio's, by at most %.3g\n",
           med, least, sum, differ, 3 * n4, maxd);
    return 0;
}
