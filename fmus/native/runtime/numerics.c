/* Numerical primitives of the native runtime (numerics.h says which Python each one twins). */
#include <math.h>
#include <string.h>

#include "numerics.h"

int substeps(double dt, double max_step) {
    /* Python: max(1, math.ceil(dt / max_step - 1e-9)), tolerant of round-off */
    if (dt <= 0.0) return 0;
    double n = ceil(dt / max_step - 1e-9);
    return n < 1.0 ? 1 : (int)n;
}

void rk4_advance(Rhs f, const void *ctx, int n_states, double *x, int n, double h) {
    /* the arithmetic of subpilot.sixdof_compiled.advance: _axpy and _rk4_sum, in order */
    double k1[RK4_MAX_STATES], k2[RK4_MAX_STATES], k3[RK4_MAX_STATES], k4[RK4_MAX_STATES], y[RK4_MAX_STATES];
    const double half = 0.5 * h, sixth = h / 6.0;
    for (int step = 0; step < n; step++) {
        f(ctx, x, k1);
        for (int i = 0; i < n_states; i++) y[i] = x[i] + half * k1[i];
        f(ctx, y, k2);
        for (int i = 0; i < n_states; i++) y[i] = x[i] + half * k2[i];
        f(ctx, y, k3);
        for (int i = 0; i < n_states; i++) y[i] = x[i] + h * k3[i];
        f(ctx, y, k4);
        for (int i = 0; i < n_states; i++)
            x[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

int solve(int n, int m, const double *a, const double *b, double *x) {
    /* Gauss-Jordan elimination on [a | b] with partial pivoting */
    double w[NUMERICS_MAX_N][2 * NUMERICS_MAX_N];
    if (n < 1 || n > NUMERICS_MAX_N || m < 1 || m > NUMERICS_MAX_N) return 0;
    const int width = n + m;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < width; j++) w[i][j] = j < n ? a[i * n + j] : b[i * m + j - n];
    for (int col = 0; col < n; col++) {
        int pivot = col;
        for (int r = col + 1; r < n; r++)
            if (fabs(w[r][col]) > fabs(w[pivot][col])) pivot = r;
        if (!(fabs(w[pivot][col]) > 0.0) || !isfinite(w[pivot][col])) return 0;
        if (pivot != col) {
            double t[2 * NUMERICS_MAX_N];
            memcpy(t, w[col], sizeof t);
            memcpy(w[col], w[pivot], sizeof t);
            memcpy(w[pivot], t, sizeof t);
        }
        const double p = w[col][col];
        for (int j = 0; j < width; j++) w[col][j] /= p;
        for (int r = 0; r < n; r++) {
            if (r == col || w[r][col] == 0.0) continue;
            const double factor = w[r][col];
            for (int j = 0; j < width; j++) w[r][j] -= factor * w[col][j];
        }
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < m; j++) x[i * m + j] = w[i][j + n];
    return 1;
}

int invert(int n, const double *a, double *inv) {
    double identity[NUMERICS_MAX_N * NUMERICS_MAX_N] = {0.0};
    if (n < 1 || n > NUMERICS_MAX_N) return 0;
    for (int i = 0; i < n; i++) identity[i * n + i] = 1.0;
    return solve(n, n, a, identity, inv);
}

/* -- the matrix exponential: Pade scaling and squaring (Higham 2005) ------------------------- */
static void matmul(int n, const double *a, const double *b, double *out) {
    double r[NUMERICS_MAX_N * NUMERICS_MAX_N];
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) {
            double s = 0.0;
            for (int k = 0; k < n; k++) s += a[i * n + k] * b[k * n + j];
            r[i * n + j] = s;
        }
    memcpy(out, r, sizeof(double) * n * n);
}

/* out = sum_k c[k] * p[k] (n x n), the terms of a Pade polynomial; identity for p[k] == NULL */
static void combine(int n, int count, const double *c, const double *const *p, double *out) {
    for (int i = 0; i < n * n; i++) out[i] = 0.0;
    for (int k = 0; k < count; k++)
        for (int i = 0; i < n * n; i++)
            out[i] += c[k] * (p[k] ? p[k][i] : (i % (n + 1) == 0 ? 1.0 : 0.0));
}

int expm(int n, const double *a, double *out) {
    /* the degrees and 1-norm bounds theta_m of Higham (2005), Table 2.3, and the Pade
       coefficients b_0 .. b_m of each degree */
    static const double THETA[5] = {1.495585217958292e-2, 2.539398330063230e-1, 9.504178996162932e-1,
                                    2.097847961257068e0, 5.371920351148152e0};
    static const int DEGREE[5] = {3, 5, 7, 9, 13};
    static const double B3[4] = {120.0, 60.0, 12.0, 1.0};
    static const double B5[6] = {30240.0, 15120.0, 3360.0, 420.0, 30.0, 1.0};
    static const double B7[8] = {17297280.0, 8648640.0, 1995840.0, 277200.0, 25200.0, 1512.0, 56.0, 1.0};
    static const double B9[10] = {17643225600.0, 8821612800.0, 2075673600.0, 302702400.0, 30270240.0,
                                  2162160.0, 110880.0, 3960.0, 90.0, 1.0};
    static const double B13[14] = {64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
                                   1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
                                   33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0};
    static const double *const B[5] = {B3, B5, B7, B9, B13};
    enum { N2 = NUMERICS_MAX_N * NUMERICS_MAX_N };
    double s_a[N2], pw[7][N2], u[N2], v[N2], t[N2], p[N2], q[N2];
    if (n < 1 || n > NUMERICS_MAX_N) return 0;
    double norm = 0.0;   /* the 1-norm: the largest column sum of |a| */
    for (int j = 0; j < n; j++) {
        double column = 0.0;
        for (int i = 0; i < n; i++) column += fabs(a[i * n + j]);
        if (column > norm || isnan(column)) norm = column;
    }
    if (!isfinite(norm)) return 0;
    int degree = 4, squarings = 0;
    for (int d = 0; d < 4; d++)
        if (norm <= THETA[d]) { degree = d; break; }
    memcpy(s_a, a, sizeof(double) * n * n);
    if (degree == 4 && norm > THETA[4]) {
        squarings = (int)ceil(log2(norm / THETA[4]));
        const double scale = ldexp(1.0, -squarings);
        for (int i = 0; i < n * n; i++) s_a[i] *= scale;
    }
    const double *b = B[degree];
    /* the even powers A^2, A^4, A^6 (and A^8 for degree 9) */
    matmul(n, s_a, s_a, pw[2]);
    const int m = DEGREE[degree];
    if (m >= 5) matmul(n, pw[2], pw[2], pw[4]);
    if (m >= 7) matmul(n, pw[4], pw[2], pw[6]);
    if (m == 13) {
        /* U = A [A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I],
           V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I */
        const double *even[4] = {pw[6], pw[4], pw[2], NULL};
        const double cu1[3] = {b[13], b[11], b[9]}, cu2[4] = {b[7], b[5], b[3], b[1]};
        const double cv1[3] = {b[12], b[10], b[8]}, cv2[4] = {b[6], b[4], b[2], b[0]};
        combine(n, 3, cu1, even, t);
        matmul(n, pw[6], t, t);
        combine(n, 4, cu2, even, p);
        for (int i = 0; i < n * n; i++) t[i] += p[i];
        matmul(n, s_a, t, u);
        combine(n, 3, cv1, even, t);
        matmul(n, pw[6], t, t);
        combine(n, 4, cv2, even, p);
        for (int i = 0; i < n * n; i++) v[i] = t[i] + p[i];
    } else {
        /* U = A sum_k b_{2k+1} A^{2k}, V = sum_k b_{2k} A^{2k} */
        const double *powers[5] = {NULL, pw[2], pw[4], pw[6], NULL};
        if (m == 9) { matmul(n, pw[6], pw[2], pw[0]); powers[4] = pw[0]; }
        double cu[5], cv[5];
        const int terms = (m + 1) / 2;
        for (int k = 0; k < terms; k++) cu[k] = b[2 * k + 1], cv[k] = b[2 * k];
        combine(n, terms, cu, powers, t);
        matmul(n, s_a, t, u);
        combine(n, terms, cv, powers, v);
    }
    /* r = (V - U)^-1 (V + U), then squared */
    for (int i = 0; i < n * n; i++) q[i] = v[i] - u[i], p[i] = v[i] + u[i];
    if (!solve(n, n, q, p, out)) return 0;
    for (int k = 0; k < squarings; k++) matmul(n, out, out, out);
    return 1;
}

int zoh(int n, int m, const double *a, const double *b, double h, double *ad, double *bd) {
    enum { N2 = NUMERICS_MAX_N * NUMERICS_MAX_N };
    const int w = n + m;
    double augmented[N2] = {0.0}, phi[N2];
    if (n < 1 || m < 0 || w > NUMERICS_MAX_N) return 0;
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) augmented[i * w + j] = a[i * n + j] * h;
        for (int j = 0; j < m; j++) augmented[i * w + n + j] = b[i * m + j] * h;
    }
    const int ok = expm(w, augmented, phi);
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) ad[i * n + j] = ok ? phi[i * w + j] : NAN;
        for (int j = 0; j < m; j++) bd[i * m + j] = ok ? phi[i * w + n + j] : NAN;
    }
    return ok;
}

/* -- numpy.random.default_rng: SeedSequence, PCG64, uniform ------------------------------------- */
/* numpy/random/bit_generator.pyx: SeedSequence's hash constants (pool of 4 32-bit words) */
enum { POOL_SIZE = 4, XSHIFT = 16 };
static const uint32_t INIT_A = 0x43b0d7e5u, MULT_A = 0x931e8875u, INIT_B = 0x8b51f9ddu, MULT_B = 0x58f38dedu,
                      MIX_MULT_L = 0xca01f9ddu, MIX_MULT_R = 0x4973f715u;

static uint32_t hashmix(uint32_t value, uint32_t *hash_const) {
    value ^= *hash_const;
    *hash_const *= MULT_A;
    value *= *hash_const;
    value ^= value >> XSHIFT;
    return value;
}

static uint32_t mix(uint32_t x, uint32_t y) {
    uint32_t result = MIX_MULT_L * x - MIX_MULT_R * y;
    result ^= result >> XSHIFT;
    return result;
}

/* a * b mod 2^128 of (high, low) halves; the 64 x 64 -> 128 product by 32-bit quarters */
static void mul128(uint64_t a_high, uint64_t a_low, uint64_t b_high, uint64_t b_low, uint64_t *high, uint64_t *low) {
    const uint64_t a0 = a_low & 0xffffffffu, a1 = a_low >> 32, b0 = b_low & 0xffffffffu, b1 = b_low >> 32;
    const uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    const uint64_t middle = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    *low = (middle << 32) | (p00 & 0xffffffffu);
    *high = p11 + (p01 >> 32) + (p10 >> 32) + (middle >> 32) + a_high * b_low + a_low * b_high;
}

/* pcg_setseq_128_step_r: state = state * PCG_DEFAULT_MULTIPLIER_128 + inc */
static void pcg64_step(Pcg64 *g) {
    uint64_t high, low;
    mul128(g->state_high, g->state_low, 2549297995355413924ull, 4865540595714422341ull, &high, &low);
    g->state_low = low + g->inc_low;
    g->state_high = high + g->inc_high + (g->state_low < low);
}

void pcg64_seed(Pcg64 *g, uint32_t seed) {
    /* SeedSequence(seed): mix_entropy of the one entropy word into the pool */
    uint32_t pool[POOL_SIZE], hash_const = INIT_A;
    for (int i = 0; i < POOL_SIZE; i++) pool[i] = hashmix(i == 0 ? seed : 0u, &hash_const);
    for (int src = 0; src < POOL_SIZE; src++)
        for (int dst = 0; dst < POOL_SIZE; dst++)
            if (src != dst) pool[dst] = mix(pool[dst], hashmix(pool[src], &hash_const));
    /* generate_state(4, uint64): 8 words cycling over the pool, read as 4 little-endian uint64 */
    uint32_t words[8];
    hash_const = INIT_B;
    for (int i = 0; i < 8; i++) {
        uint32_t value = pool[i % POOL_SIZE];
        value ^= hash_const;
        hash_const *= MULT_B;
        value *= hash_const;
        value ^= value >> XSHIFT;
        words[i] = value;
    }
    uint64_t w[4];
    for (int i = 0; i < 4; i++) w[i] = (uint64_t)words[2 * i] | ((uint64_t)words[2 * i + 1] << 32);
    /* pcg64_set_seed(state = (w0, w1), inc = (w2, w3)), pcg_setseq_128_srandom_r */
    g->state_high = 0, g->state_low = 0;
    g->inc_high = (w[2] << 1) | (w[3] >> 63), g->inc_low = (w[3] << 1) | 1u;
    pcg64_step(g);
    const uint64_t low = g->state_low + w[1];
    g->state_high = g->state_high + w[0] + (low < w[1]);
    g->state_low = low;
    pcg64_step(g);
}

uint64_t pcg64_next64(Pcg64 *g) {
    /* pcg_setseq_128_xsl_rr_64_random_r: step, then rotate (high ^ low) right by the top 6 bits */
    pcg64_step(g);
    const uint64_t x = g->state_high ^ g->state_low;
    const unsigned rot = (unsigned)(g->state_high >> 58);
    return (x >> rot) | (x << ((64u - rot) & 63u));
}

double pcg64_uniform(Pcg64 *g, double low, double high) {
    const double range = high - low;   /* Generator.uniform: rng = high - low; random_uniform */
    return low + range * ((double)(pcg64_next64(g) >> 11) * (1.0 / 9007199254740992.0));
}
